"""Tests of uavthreat_env.scenarios.registry: names, make_scenario, register/unregister."""

from __future__ import annotations

import pytest

from uavthreat_env import HexGrid, Scenario, ScenarioError
from uavthreat_env.scenarios import (
    ScenarioFileError,
    make_scenario,
    paper_section8,
    register_scenario,
    save_scenario,
    scenario_names,
    tiny,
    unregister_scenario,
)

from .scenario_cases import scenarios_equal


# -------------------------------------------------------------------------- registry
def test_scenarios__registry_names_and_make():
    assert {"paper", "random-areas", "tiny"} <= set(scenario_names())
    assert scenario_names() == sorted(scenario_names())
    assert make_scenario("paper", seed=3).risk.equals(paper_section8(3).risk)
    assert make_scenario("random-areas", rows=8, cols=9, grid="hex").grid == HexGrid(8, 9)
    assert make_scenario("tiny").name == "tiny"


def test_scenarios__registry_unknown_name_lists_known():
    with pytest.raises(ScenarioError) as err:
        make_scenario("papr")
    msg = str(err.value)
    assert "'papr'" in msg and all(n in msg for n in ("paper", "random-areas", "tiny"))


def test_scenarios__registry_bad_parameter():
    with pytest.raises(ScenarioError, match=r"tiny.*\['seed'\].*model"):
        make_scenario("tiny", seed=1)


def test_scenarios__register_new_and_duplicates():
    def mine(n_uavs: int = 1) -> Scenario:
        return tiny(n_uavs=n_uavs).replace(name="mine")

    register_scenario("test-mine", mine)
    try:
        assert "test-mine" in scenario_names()
        assert make_scenario("test-mine", n_uavs=2).n_uavs == 2
        with pytest.raises(ScenarioError, match="already registered"):
            register_scenario("test-mine", mine)
        register_scenario("test-mine", lambda: 42, overwrite=True)
        with pytest.raises(ScenarioError, match="returned int"):
            make_scenario("test-mine")
    finally:
        unregister_scenario("test-mine")
    assert "test-mine" not in scenario_names()
    with pytest.raises(ScenarioError, match="not registered"):
        unregister_scenario("test-mine")
    with pytest.raises(ScenarioError, match="not callable"):
        register_scenario("test-x", 3)
    with pytest.raises(ScenarioError, match="name="):
        register_scenario("x.npz", tiny)


def test_scenarios__make_scenario_loads_files(tmp_path):
    path = tmp_path / "t.npz"
    save_scenario(tiny(), path)
    assert scenarios_equal(make_scenario(str(path)), tiny())
    assert scenarios_equal(make_scenario(path), tiny())
    with pytest.raises(ScenarioError, match="takes no parameters"):
        make_scenario(str(path), seed=1)
    with pytest.raises(ScenarioFileError, match="no such file"):
        make_scenario(str(tmp_path / "missing.npz"))
