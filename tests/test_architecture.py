"""The architecture, checked on the source: the import graph and the size of the code.

The graph is built from the syntax trees (``ast``) of every module of ``uavthreat_env``,
``planners``, ``baselines`` and ``uavthreat``, with every import statement, also those inside
functions (a lazy import hides a cycle from the interpreter, not from the design) and calls of
``__import__`` / ``importlib.import_module`` with a literal module name. The rules:

* no cycles among project modules;
* the four layers import downward only (:data:`LAYERS`): ``uavthreat_env`` (the world) imports
  no other layer; ``planners`` imports of ``uavthreat_env`` only the geometry and the risk it
  plans on (:data:`PLANNER_WORLD_MODULES`), never the environments or the simulation;
  ``baselines`` (policies and learning) never imports ``uavthreat`` (the application);
* only ``uavthreat.cli`` parses arguments (imports ``argparse``), and no other module imports a
  command module of ``uavthreat.cli``;
* no module imports another module's private names (``from x import _y``);
* no package exports a name that is also the name of one of its modules (``env`` the
  function against ``env`` the module: importing the module would rebind the name);
* sizes a reader can hold in mind: a file of at most :data:`MAX_FILE_LINES` lines unless its
  docstring gives the reason in a paragraph that starts with ``Length:``; a function of at
  most :data:`MAX_FUNCTION_LINES` lines and :data:`MAX_POSITIONAL` positional parameters
  (``self`` and keyword-only parameters not counted).

Each test lists every violation it finds. Run this file as a script to print them without
pytest: ``python tests/test_architecture.py``.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("uavthreat_env", "planners", "baselines", "uavthreat")
#: The layers, lowest first: a module imports from its own layer and the layers below it.
LAYERS = PACKAGES
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 150
MAX_POSITIONAL = 12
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
        if LAYERS.index(ttop) > LAYERS.index(top):
            out.append(f"{mod}:{line} imports {target}: {top} imports no layer above it ({ttop})")
        elif top == "planners" and ttop == "uavthreat_env" and target not in PLANNER_WORLD_MODULES:
            out.append(
                f"{mod}:{line} imports {target}: planners import only "
                f"{sorted(PLANNER_WORLD_MODULES)} of uavthreat_env"
            )
        elif (
            target.startswith("uavthreat.cli.")
            and target != "uavthreat.cli.args"
            and not mod.startswith("uavthreat.cli")
        ):
            out.append(f"{mod}:{line} imports the command module {target}: library code never does")
    return sorted(set(out))


def private_import_violations() -> list[str]:
    _, imports = import_graph()
    return sorted(
        f"{mod}:{line} imports the private name {name!r} of {target}"
        for mod, line, target, name in imports
        if name.startswith("_") and not name.startswith("__") and target != mod
    )


def external_imports(source: str) -> Iterator[tuple[str, int]]:
    """``(top-level module, line)`` of every import statement in ``source``."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0], node.lineno
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            yield node.module.split(".")[0], node.lineno


def argparse_violations() -> list[str]:
    out = []
    for name, path in module_files().items():
        if name == "uavthreat.cli" or name.startswith("uavthreat.cli."):
            continue
        for top, line in external_imports(path.read_text(encoding="utf-8")):
            if top == "argparse":
                out.append(f"{name}:{line} imports argparse: only uavthreat.cli parses arguments")
    return sorted(out)


def exported_names(source: str) -> set[str]:
    """The names a package's ``__init__`` binds at module level (imports, defs, assignments)."""
    names: set[str] = set()
    for node in ast.parse(source).body:
        if isinstance(node, ast.ImportFrom | ast.Import):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            continue
    return names


def shadowing_violations(modules: dict[str, Path] | None = None) -> list[str]:
    """A package whose ``__init__`` binds a name that is also one of its submodules' names,
    other than by importing that very submodule."""
    modules = module_files() if modules is None else modules
    out = []
    for name, path in modules.items():
        if path.name != "__init__.py":
            continue
        subs = {m.rpartition(".")[2] for m in modules if m.rpartition(".")[0] == name}
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            bound: list[str] = []
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                for a in node.names:
                    # "from . import sub" / "from pkg import sub" binds the module itself: fine
                    if (node.level == 1 and not base) or base == name:
                        if a.name in subs and (a.asname or a.name) == a.name:
                            continue
                    bound.append(a.asname or a.name)
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                bound.append(node.name)
            elif isinstance(node, ast.Assign):
                bound += [t.id for t in node.targets if isinstance(t, ast.Name)]
            for b in bound:
                if b in subs:
                    out.append(
                        f"{name} binds {b!r}, the name of its module {name}.{b}: rename one "
                        "(importing the module would rebind the name)"
                    )
    return sorted(out)


def has_length_reason(source: str) -> bool:
    doc = ast.get_docstring(ast.parse(source)) or ""
    return any(par.strip().startswith("Length:") for par in doc.split("\n\n"))


def size_violations(modules: dict[str, Path] | None = None) -> list[str]:
    modules = module_files() if modules is None else modules
    out = []
    for name, path in modules.items():
        source = path.read_text(encoding="utf-8")
        n_lines = source.count("\n")
        if n_lines > MAX_FILE_LINES and not has_length_reason(source):
            out.append(
                f"{name}: {n_lines} lines (limit {MAX_FILE_LINES}): split it, or give the reason "
                "in a docstring paragraph that starts with 'Length:'"
            )
        for node in ast.walk(ast.parse(source)):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            lines = node.end_lineno - node.lineno + 1
            positional = node.args.posonlyargs + node.args.args
            if positional and positional[0].arg in ("self", "cls"):
                positional = positional[1:]
            if lines > MAX_FUNCTION_LINES:
                out.append(
                    f"{name}:{node.lineno} {node.name}: {lines} lines (limit {MAX_FUNCTION_LINES})"
                )
            if len(positional) > MAX_POSITIONAL:
                out.append(
                    f"{name}:{node.lineno} {node.name}: {len(positional)} positional parameters "
                    f"(limit {MAX_POSITIONAL}; group them in a NamedTuple or make options keyword-only)"
                )
    return sorted(out)


# ---------------------------------------------------------------------------- tests
def test_architecture__the_graph_sees_function_level_imports():
    # the checker itself: a lazy import inside a function is an edge like any other
    graph, _ = import_graph()
    assert "baselines.agents" in graph["uavthreat.experiments.model_eval"]  # inside a function
    assert "uavthreat.experiments.sweeps.sweep_config" in graph["uavthreat.experiments.sweeps"]
    src = 'def f():\n    from .b import _hidden\n    return __import__("p.c", fromlist=["X"])\n'
    mods = {m: ROOT for m in ("p", "p.a", "p.b", "p.c")}
    got = sorted(imports_of("p.a", src, False, mods), key=str)
    assert got == [("p.b", 2, "_hidden"), ("p.c", 3, None)]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_architecture__the_size_and_name_checks_see_what_they_should(tmp_path):
    # the checkers themselves, on a tiny package written here
    pkg = tmp_path / "p"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .env import env\nfrom . import sim\n")
    (pkg / "env.py").write_text("def env():\n    pass\n")
    (pkg / "sim.py").write_text(
        "def big("
        + ", ".join(f"a{i}" for i in range(13))
        + "):\n"
        + "    x = 0\n" * 151
        + "def fine(self, a, b, *, c, d, e, f, g, h, i, j, k, l, m, n):\n    pass\n"
    )
    mods = {"p": pkg / "__init__.py", "p.env": pkg / "env.py", "p.sim": pkg / "sim.py"}
    assert len(shadowing_violations(mods)) == 1 and "'env'" in shadowing_violations(mods)[0]
    sizes = size_violations(mods)
    assert any("big: 152 lines" in v for v in sizes)
    assert any("big: 13 positional" in v for v in sizes)
    assert not any("fine" in v for v in sizes)
    (pkg / "long.py").write_text('"""Doc.\n\nLength: one table.\n"""\n' + "x = 1\n" * 700)
    (pkg / "longer.py").write_text('"""Doc."""\n' + "x = 1\n" * 700)
    mods = {"p.long": pkg / "long.py", "p.longer": pkg / "longer.py"}
    assert [v.split(":")[0] for v in size_violations(mods)] == ["p.longer"]


def test_architecture__no_import_cycles():
    found = cycle_violations()
    assert not found, "import cycles:\n" + "\n".join(found)


def test_architecture__layers_import_downward_only():
    found = layer_violations()
    assert not found, "layer violations:\n" + "\n".join(found)


def test_architecture__no_private_imports_across_modules():
    found = private_import_violations()
    assert not found, "private names imported:\n" + "\n".join(found)


def test_architecture__only_the_cli_parses_arguments():
    found = argparse_violations()
    assert not found, "argparse outside uavthreat.cli:\n" + "\n".join(found)


def test_architecture__no_module_named_like_a_name_its_package_binds():
    found = shadowing_violations()
    assert not found, "\n".join(found)


def test_architecture__files_and_functions_a_reader_can_hold_in_mind():
    found = size_violations()
    assert not found, "too big:\n" + "\n".join(found)


if __name__ == "__main__":
    problems = (
        cycle_violations()
        + layer_violations()
        + private_import_violations()
        + argparse_violations()
        + shadowing_violations()
        + size_violations()
    )
    print("\n".join(problems) or "no violations")
    sys.exit(1 if problems else 0)
