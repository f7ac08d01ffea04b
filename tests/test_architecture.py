"""The architecture, checked on the source: the import graph of the project's modules.

The graph is built from the syntax trees (``ast``) of every module of ``uavthreat_env``,
``planners`` and ``baselines``, with every import statement, also those inside functions
(a lazy import hides a cycle from the interpreter, not from the design) and calls of
``__import__`` / ``importlib.import_module`` with a literal module name. The rules:

* no cycles among project modules;
* ``uavthreat_env`` (the world) imports neither ``planners`` nor ``baselines``;
* ``planners`` never imports ``baselines``, and of ``uavthreat_env`` only the geometry and the
  risk it plans on (:data:`PLANNER_WORLD_MODULES`), never the environments or the simulation;
* no module imports another module's private names (``from x import _y``).

Each test lists every violation it finds. Run this file as a script to print the graph's
violations without pytest: ``python tests/test_architecture.py``.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("uavthreat_env", "planners", "baselines")
#: The modules of uavthreat_env that planners may import.
PLANNER_WORLD_MODULES = frozenset(
    {
        "uavthreat_env.grid",
        "uavthreat_env.risk",
        "uavthreat_env.kinematics",
        "uavthreat_env.validation",
        "uavthreat_env.errors",
        # the exact outcome DP (strategies score teams with it) and its error/report types:
        # pure math on a RiskMap, no simulator behind them
        "uavthreat_env.exact",
        "uavthreat_env.report",
    }
)


def module_files() -> dict[str, Path]:
    """Project module name -> file (``pkg/__init__.py`` is ``pkg``)."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def imports_of(
    name: str, source: str, is_package: bool, modules: dict[str, Path]
) -> Iterator[tuple[str, int, str | None]]:
    """``(imported module, line, imported name or None)`` of every import in ``source``."""
    tree = ast.parse(source)
    package = name if is_package else name.rpartition(".")[0]

    def known(mod: str) -> str | None:
        # the longest project module that mod is or lies in
        while mod:
            if mod in modules:
                return mod
            mod = mod.rpartition(".")[0]
        return None

    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Call)
            and (
                (isinstance(node.func, ast.Name) and node.func.id == "__import__")
                or (isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
            )
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            # __import__("pkg.mod") / importlib.import_module("pkg.mod") with a literal name
            target = known(node.args[0].value)
            if target:
                yield target, node.lineno, None
        elif isinstance(node, ast.Import):
            for alias in node.names:
                target = known(alias.name)
                if target:
                    yield target, node.lineno, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in modules:
                    yield sub, node.lineno, None  # a submodule
                else:
                    target = known(base)
                    if target:
                        yield target, node.lineno, alias.name


def import_graph() -> tuple[dict[str, set[str]], list[tuple[str, int, str, str]]]:
    """Edges between project modules, and every ``(module, line, target, name)`` import."""
    modules = module_files()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    imports = []
    for name, path in modules.items():
        source = path.read_text(encoding="utf-8")
        for target, line, imported in imports_of(name, source, path.name == "__init__.py", modules):
            if target != name:
                graph[name].add(target)
            imports.append((name, line, target, imported or ""))
    return graph, imports


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def cycle_violations() -> list[str]:
    graph, _ = import_graph()
    out = []
    for comp in cycles(graph):
        members = set(comp)
        edges = sorted(f"{a} -> {b}" for a in comp for b in graph[a] if b in members)
        out.append(f"cycle among {comp}: {'; '.join(edges)}")
    return out


def layer_violations() -> list[str]:
    _, imports = import_graph()
    out = []
    for mod, line, target, _name in imports:
        top, ttop = mod.split(".")[0], target.split(".")[0]
        if top == "uavthreat_env" and ttop in ("planners", "baselines"):
            out.append(f"{mod}:{line} imports {target}: uavthreat_env imports no other layer")
        elif top == "planners" and ttop == "baselines":
            out.append(f"{mod}:{line} imports {target}: planners never import baselines")
        elif top == "planners" and ttop == "uavthreat_env" and target not in PLANNER_WORLD_MODULES:
            out.append(
                f"{mod}:{line} imports {target}: planners import only "
                f"{sorted(PLANNER_WORLD_MODULES)} of uavthreat_env"
            )
    return sorted(set(out))


def private_import_violations() -> list[str]:
    _, imports = import_graph()
    return sorted(
        f"{mod}:{line} imports the private name {name!r} of {target}"
        for mod, line, target, name in imports
        if name.startswith("_") and not name.startswith("__") and target != mod
    )


# ---------------------------------------------------------------------------- tests
def test_architecture__the_graph_sees_function_level_imports():
    # the checker itself: a lazy import inside a function is an edge like any other
    graph, _ = import_graph()
    assert "baselines.train" in graph["baselines.model_eval"]  # imported inside a function
    assert "baselines.strategy_eval" in graph["baselines.compare"]  # a relative import
    assert "baselines.sweep.config" in graph["baselines.sweep"]  # a package's own submodule
    src = 'def f():\n    from .b import _hidden\n    return __import__("p.c", fromlist=["X"])\n'
    mods = {m: ROOT for m in ("p", "p.a", "p.b", "p.c")}
    got = sorted(imports_of("p.a", src, False, mods), key=str)
    assert got == [("p.b", 2, "_hidden"), ("p.c", 3, None)]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_architecture__no_import_cycles():
    found = cycle_violations()
    assert not found, "import cycles:\n" + "\n".join(found)


def test_architecture__layers_import_downward_only():
    found = layer_violations()
    assert not found, "layer violations:\n" + "\n".join(found)


def test_architecture__no_private_imports_across_modules():
    found = private_import_violations()
    assert not found, "private names imported:\n" + "\n".join(found)


if __name__ == "__main__":
    problems = cycle_violations() + layer_violations() + private_import_violations()
    print("\n".join(problems) or "no violations")
    sys.exit(1 if problems else 0)
