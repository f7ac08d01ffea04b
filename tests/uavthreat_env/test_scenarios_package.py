"""Tests of the layout of uavthreat_env.scenarios: one registration place, no import cycle."""

from __future__ import annotations

import ast
import pathlib

import pytest

import uavthreat_env.scenarios as scenarios
from uavthreat_env.scenario import ScenarioError
from uavthreat_env.scenarios import BUILTIN_SCENARIOS, make_scenario, scenario_names
from uavthreat_env.scenarios.common import check_model, make_grid, scenario_rng

PACKAGE = pathlib.Path(scenarios.__file__).parent


def _sibling_imports(path: pathlib.Path) -> set[str]:
    """Modules of the package that ``path`` imports (``from .x import ...``)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module is None:  # ``from . import x`` would go through __init__
                out.add("__init__")
            else:
                out.add(node.module.split(".")[0])
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.startswith("uavthreat_env.scenarios"):
                out.add("__init__")
    return out


def test_scenarios_package__submodules_form_no_import_cycle():
    graph = {p.stem: _sibling_imports(p) for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    for name, deps in graph.items():
        assert "__init__" not in deps, f"{name} imports the package itself"
    done: set[str] = set()

    def visit(name: str, stack: tuple[str, ...]) -> None:
        assert name not in stack, f"import cycle {' -> '.join(stack + (name,))}"
        if name in done:
            return
        for dep in graph.get(name, ()):
            visit(dep, stack + (name,))
        done.add(name)

    for name in graph:
        visit(name, ())


def test_scenarios_package__every_builtin_is_registered_from_the_catalog():
    assert set(BUILTIN_SCENARIOS) == {
        "paper",
        "paper-dynamic",
        "random-areas",
        "tiny",
        "barrier",
        "closed-loop",
    }
    assert set(BUILTIN_SCENARIOS) <= set(scenario_names())
    for name, factory in BUILTIN_SCENARIOS.items():
        assert scenarios.registry.make_scenario is make_scenario
        assert make_scenario(name).name == factory().name
    # only the catalog registers: no generator module calls register_scenario
    for path in PACKAGE.glob("*.py"):
        if path.stem not in ("catalog", "registry", "__init__"):
            assert "register_scenario(" not in path.read_text(), path.name


def test_scenarios_package__old_top_level_modules_are_gone():
    root = PACKAGE.parent
    for old in ("scenarios.py", "scenarios_dynamic.py", "scenarios_extra.py"):
        assert not (root / old).exists(), old


def test_scenarios_package__names_of_the_old_modules_still_import():
    from uavthreat_env.scenarios import (  # noqa: F401
        DYNAMIC_AREAS,
        GRID_KINDS,
        REPORT_CELLS,
        TRIGGERS,
        ThreatArea,
        barrier,
        paint_areas,
        paper_dynamic,
        register_scenario,
    )


@pytest.mark.parametrize("seed, match", [(None, "seed=None"), (True, "seed=True"), (-1, "seed=-1")])
def test_scenario_rng__refuses_bad_seeds(seed, match):
    with pytest.raises(ScenarioError, match=match):
        scenario_rng(seed)
    for name in ("paper", "random-areas", "barrier", "paper-dynamic"):
        with pytest.raises(ScenarioError, match=match):
            make_scenario(name, seed=seed)


def test_common_helpers__grid_kinds_and_models():
    assert make_grid("hex", 3, 4, 1.0).kind == "hex"
    assert make_grid("square4", 3, 4, 2.0).connectivity == 4
    assert check_model("independent") == "independent"
    with pytest.raises(ScenarioError, match="grid='tri' is unknown"):
        make_grid("tri", 3, 4, 1.0)
    with pytest.raises(ScenarioError, match="model=3 is unknown"):
        check_model(3)
