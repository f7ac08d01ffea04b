"""Property-based bad-input suite of the planners: every public function and constructor of
``planners`` gets wrong types, NaN and infinities, non-integral and huge values, wrong shapes
and out-of-grid cells (``tests/uavthreat_env/bad_inputs_cases.BAD``) in one argument at a time.
Each call must return a correct result or raise a ``ValueError`` (subclasses allowed) naming the
argument, within the hypothesis deadline; any other exception (TypeError, IndexError, a numba
typing error from inside a kernel) fails the test."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planners import (
    DStarLite,
    IncrementalBellmanFord,
    Labels,
    Path,
    cost_to_go,
    count_heading_changes,
    dijkstra_cost_to_go,
    heading_sequence,
    link_weights,
    max_r_min,
    path_from_cells,
    plan_heading,
    plan_path,
    plan_team,
    polygonal_path,
    refine_path,
    repair_labels,
)
from planners.distributed import MapChange, simulate_async_bellman_ford
from planners.heading_cost import HeadingLabels, heading_cost_to_go
from planners.team.queries import TargetPlanner
from planners.team.strategies import STRATEGIES, team_paths
from planners.time_expanded import TimedPath, plan_time_expanded
from tests.fuzzing import examples
from tests.uavthreat_env.bad_inputs_cases import BAD, COUNTS, outcome, summary
from uavthreat_env import HexGrid, RiskMap, SquareGrid

FAST = settings(
    max_examples=examples(100), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)

GRIDS = {
    "square8": SquareGrid(3, 4),
    "square4": SquareGrid(3, 4, connectivity=4),
    "hex": HexGrid(3, 4),
}
RISKS = {k: RiskMap.from_kill_probability(g, 0.1) for k, g in GRIDS.items()}
# cells outside the 3 x 4 grids, in both spellings
OUT_OF_GRID = st.sampled_from([(3, 0), (0, 4), (-1, 0), (0, -1), 12, -1, (1, 2, 3), (1,), (1.5, 2)])
BAD_CELL = BAD | st.tuples(st.just("out_of_grid"), OUT_OF_GRID)


@pytest.fixture(scope="module", autouse=True)
def _compiled_kernels():
    """Compile every numba kernel once, so the hypothesis deadline measures calls, not compiles."""
    for kind, risk in RISKS.items():
        for method in ("bellman-ford", "dijkstra"):
            plan_path(risk, (0, 0), (2, 3), method=method)
            plan_path(risk, (0, 0), (2, 3), method=method, turn_penalty=0.5)
        d = DStarLite(risk, (2, 3))
        d.plan((0, 0))
        d.update([0], [0.5])
        d.settle()
        ibf = IncrementalBellmanFord(GRIDS[kind], link_weights(risk), 11)
        ibf.update([0], [0.5])
        cost_to_go(GRIDS[kind], link_weights(risk), 11, init=np.full(12, np.inf))
        simulate_async_bellman_ford(risk, (2, 3), changes=[MapChange(1.0, [0], [0.5])])
        for strategy in STRATEGIES:
            pen = 0.5 if strategy == "sequential-penalty" else None
            team_paths(risk, (0, 0), (2, 3), 2, strategy, penalty=pen, max_rounds=2)
        refine_path(GRIDS[kind], plan_path(risk, (0, 0), (2, 3)), 0.1, on_violation="flag")
        heading_cost_to_go(GRIDS[kind], link_weights(risk), 11, turn_penalty=0.5)


def _other(planner) -> int:
    """A cell other than the planner's target, to plan from."""
    return 0 if planner.target != 0 else planner.grid.n_cells - 1


def _path(p) -> None:
    assert isinstance(p, Path) and len(p.cells) >= 2, p


def _team(ps) -> None:
    assert isinstance(ps, list) and ps and all(isinstance(p, Path) for p in ps), ps


def _labels(lab) -> None:
    assert isinstance(lab, Labels) and np.all(lab.distance >= 0), lab


def _call(target, fn, defaults, arg, value, check=None):
    kwargs = dict(defaults)
    kwargs[arg] = value
    return lambda: fn(**kwargs)


def _cat(bad):
    return bad[0], bad[1]


# ------------------------------------------------------------------------------ plan_path
PLAN_PATH_ARGS = {
    "origin": (0, 0),
    "target": (2, 3),
    "c": 0.0,
    "method": "bellman-ford",
    "labels": None,
    "penalty": None,
    "turn_penalty": 0.0,
    "max_turn": None,
    "initial_heading": None,
    "r_min": None,
}


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    method=st.sampled_from(["bellman-ford", "dijkstra"]),
    heading=st.booleans(),
    arg=st.sampled_from(sorted(PLAN_PATH_ARGS) + ["risk"]),
    bad=BAD_CELL,
)
def test_bad_inputs__plan_path(kind, method, heading, arg, bad):
    category, value = _cat(bad)
    kwargs = dict(PLAN_PATH_ARGS, risk=RISKS[kind], method=method)
    if heading and arg not in ("turn_penalty", "labels"):
        kwargs["turn_penalty"] = 0.5  # the heading-aware planner reads the other options
    kwargs[arg] = value
    outcome("plan_path", category, lambda: plan_path(**kwargs), arg, _path)


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    method=st.sampled_from(["bellman-ford", "dijkstra"]),
    arg=st.sampled_from(["risk", "origin", "target", "n_uavs", "penalty", "c", "method"]),
    bad=BAD_CELL,
)
def test_bad_inputs__plan_team(kind, method, arg, bad):
    category, value = _cat(bad)
    kwargs = {
        "risk": RISKS[kind],
        "origin": (0, 0),
        "target": (2, 3),
        "n_uavs": 2,
        "penalty": 0.5,
        "c": 0.0,
        "method": method,
    }
    kwargs[arg] = value
    outcome("plan_team", category, lambda: plan_team(**kwargs), arg, _team)


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    strategy=st.sampled_from(STRATEGIES),
    arg=st.sampled_from(
        [
            "risk",
            "origin",
            "target",
            "n_uavs",
            "strategy",
            "c",
            "penalty",
            "k",
            "method",
            "penalties",
            "max_rounds",
        ]
    ),
    bad=BAD_CELL,
)
def test_bad_inputs__team_paths(kind, strategy, arg, bad):
    category, value = _cat(bad)
    kwargs = {
        "risk": RISKS[kind],
        "origin": (0, 0),
        "target": (2, 3),
        "n_uavs": 2,
        "strategy": strategy,
        "penalty": 0.5 if strategy == "sequential-penalty" else None,
        "penalties": (0.0, 0.5),
        "max_rounds": 2,
    }
    kwargs[arg] = value
    outcome(f"team_paths[{strategy}]", category, lambda: team_paths(**kwargs), arg, _team)


# ------------------------------------------------------------------------------ weights, labels
@FAST
@given(kind=st.sampled_from(sorted(GRIDS)), arg=st.sampled_from(["risk", "c", "penalty"]), bad=BAD)
def test_bad_inputs__link_weights(kind, arg, bad):
    category, value = bad
    kwargs = {"risk": RISKS[kind], "c": 0.0, "penalty": None}
    kwargs[arg] = value

    def check(w):
        assert w.shape == (GRIDS[kind].n_cells,) and np.all(w >= 0)

    outcome("link_weights", category, lambda: link_weights(**kwargs), arg, check)


LABEL_FNS = {
    "cost_to_go": (cost_to_go, "init"),
    "dijkstra_cost_to_go": (dijkstra_cost_to_go, "stop_at"),
    "IncrementalBellmanFord": (IncrementalBellmanFord, "labels"),
}


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    name=st.sampled_from(sorted(LABEL_FNS)),
    which=st.integers(0, 3),
    bad=BAD_CELL,
)
def test_bad_inputs__label_solvers(kind, name, which, bad):
    category, value = _cat(bad)
    fn, extra = LABEL_FNS[name]
    grid = GRIDS[kind]
    kwargs = {"grid": grid, "weights": link_weights(RISKS[kind]), "target": 11}
    arg = ["grid", "weights", "target", extra][which]
    kwargs[arg] = value

    def check(res):
        _labels(res.labels() if name == "IncrementalBellmanFord" else res)

    outcome(name, category, lambda: fn(**kwargs), arg, check)


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(["cells", "weights"]),
    bad=BAD,
)
def test_bad_inputs__incremental_update_and_repair(kind, arg, bad):
    category, value = bad
    grid = GRIDS[kind]
    w = link_weights(RISKS[kind])
    ibf = IncrementalBellmanFord(grid, w, 11)
    kwargs = {"cells": [0, 1], "weights": [0.5, 0.5]}
    kwargs[arg] = value
    outcome(
        "IncrementalBellmanFord.update",
        category,
        lambda: ibf.update(**kwargs),
        ["cells", "weights"],  # a length mismatch is named by either
        lambda _: _labels(ibf.labels()),
    )
    labels = cost_to_go(grid, w, 11)
    outcome("repair_labels", category, lambda: repair_labels(labels, value), "weights", _labels)


@FAST
@given(kind=st.sampled_from(sorted(GRIDS)), bad=BAD)
def test_bad_inputs__repair_labels_labels(kind, bad):
    category, value = bad
    w = link_weights(RISKS[kind])
    outcome("repair_labels", category, lambda: repair_labels(value, w), "labels", _labels)


# ------------------------------------------------------------------------------ D* Lite, queries
@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(["risk", "target", "c", "origin", "cells", "p_kill"]),
    bad=BAD_CELL,
)
def test_bad_inputs__dstar_lite(kind, arg, bad):
    category, value = _cat(bad)
    ctor = {"risk": RISKS[kind], "target": (2, 3), "c": 0.0}
    if arg in ctor:
        ctor[arg] = value
        outcome(
            "DStarLite",
            category,
            lambda: DStarLite(**ctor),
            arg,
            lambda d: _path(d.plan(_other(d))),
        )
        return
    d = DStarLite(**ctor)
    if arg == "origin":
        outcome("DStarLite.plan", category, lambda: d.plan(value), "origin", _path)
        return
    upd = {"cells": [0, 1], "p_kill": [0.5, 0.2]}
    upd[arg] = value
    outcome(
        "DStarLite.update",
        category,
        lambda: d.update(**upd),
        arg,
        lambda _: (d.settle(), _path(d.plan((0, 0)))),
    )


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(["risk", "target", "c", "origin", "penalty", "n_uavs", "team_penalty"]),
    bad=BAD_CELL,
)
def test_bad_inputs__target_planner(kind, arg, bad):
    category, value = _cat(bad)
    ctor = {"risk": RISKS[kind], "target": (2, 3), "c": 0.0}
    if arg in ctor:
        ctor[arg] = value
        outcome(
            "TargetPlanner",
            category,
            lambda: TargetPlanner(**ctor),
            arg,
            lambda t: _path(t.plan(_other(t))),
        )
        return
    tp = TargetPlanner(**ctor)
    if arg in ("origin", "penalty"):
        kw = {"origin": (0, 0), "penalty": None, arg: value}
        outcome("TargetPlanner.plan", category, lambda: tp.plan(**kw), arg, _path)
        return
    kw = {"origin": (0, 0), "n_uavs": 2, "penalty": 0.5}
    kw["penalty" if arg == "team_penalty" else arg] = value
    outcome(
        "TargetPlanner.plan_team",
        category,
        lambda: tp.plan_team(**kw),
        "penalty" if arg == "team_penalty" else arg,
        _team,
    )


# ------------------------------------------------------------------------------ heading
@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(
        ["risk", "origin", "target", "c", "turn_penalty", "max_turn", "initial_heading", "r_min"]
    ),
    bad=BAD_CELL,
)
def test_bad_inputs__plan_heading(kind, arg, bad):
    category, value = _cat(bad)
    kwargs = {"risk": RISKS[kind], "origin": (0, 0), "target": (2, 3), "turn_penalty": 0.5}
    kwargs[arg] = value

    def check(hp):
        _path(hp.path)

    outcome("plan_heading", category, lambda: plan_heading(**kwargs), arg, check)


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(["grid", "weights", "target", "max_turn", "turn_penalty"]),
    bad=BAD_CELL,
)
def test_bad_inputs__heading_cost_to_go(kind, arg, bad):
    category, value = _cat(bad)
    grid = GRIDS[kind]
    kwargs = {
        "grid": grid,
        "weights": link_weights(RISKS[kind]),
        "target": 11,
        "max_turn": 1,
        "turn_penalty": 0.5,
    }
    kwargs[arg] = value

    def check(lab):
        assert isinstance(lab, HeadingLabels), lab
        assert lab.distance.shape == (grid.n_cells, grid.max_degree), lab.distance.shape
        assert np.all(lab.distance >= 0.0), lab.distance

    outcome("heading_cost_to_go", category, lambda: heading_cost_to_go(**kwargs), arg, check)


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(["grid", "p_kill", "origin", "target", "max_moves", "start", "stay"]),
    bad=BAD,
)
def test_bad_inputs__plan_time_expanded(kind, arg, bad):
    category, value = _cat(bad)
    grid = GRIDS[kind]
    kwargs = {
        "grid": grid,
        "p_kill": RISKS[kind].p_kill,
        "origin": 0,
        "target": 11,
        "max_moves": 8,
        "start": 0,
        "stay": True,
    }
    kwargs[arg] = value

    def check(w):
        assert isinstance(w, TimedPath), w
        assert 0.0 <= w.survival <= 1.0, w
        if w.moves >= 0:
            assert int(w.cells[0]) == kwargs["origin"] and int(w.cells[-1]) == kwargs["target"]

    outcome("plan_time_expanded", category, lambda: plan_time_expanded(**kwargs), arg, check)


@pytest.mark.parametrize(
    ("arg", "value", "match"),
    [
        ("stay", "no", r"^stay='no' is not a bool"),
        ("p_kill", np.zeros(12, dtype=bool), r"^p_kill has dtype bool"),
        ("p_kill", np.full(12, 0.1 + 0.5j), r"^p_kill has dtype complex128"),
        ("grid", "g", r"^grid='g' is not a Grid"),
    ],
)
def test_bad_inputs__plan_time_expanded_casts_nothing(arg, value, match):
    # "no" was taken for stay=True, a bool or complex map was cast (the imaginary part dropped
    # with only a ComplexWarning), and a string grid failed with an AttributeError
    kwargs = {"grid": GRIDS["square8"], "p_kill": np.full(12, 0.1), "origin": 0, "target": 11}
    kwargs[arg] = value
    with pytest.raises(ValueError, match=match):
        plan_time_expanded(max_moves=8, **kwargs)


@pytest.mark.parametrize("value", [np.zeros((2, 2)), np.array([0.5, 0.5]), [0.5], "0.5", True])
@pytest.mark.parametrize("planner", ["plan_path", "plan_heading", "heading_cost_to_go"])
def test_bad_inputs__turn_penalty_is_one_real_number(planner, value):
    # an array once reached plan_path's truth test (numpy's "truth value of an array is
    # ambiguous", naming no argument), and heading_cost_to_go's isfinite (a TypeError on "0.5")
    risk = RISKS["square8"]
    call = {
        "plan_path": lambda tp: plan_path(risk, (0, 0), (2, 3), turn_penalty=tp),
        "plan_heading": lambda tp: plan_heading(risk, (0, 0), (2, 3), turn_penalty=tp),
        "heading_cost_to_go": lambda tp: heading_cost_to_go(
            risk.grid, link_weights(risk), 11, turn_penalty=tp
        ),
    }[planner]
    with pytest.raises(ValueError, match=r"(?s)^turn_penalty=.* is not a real number"):
        call(value)
    assert call(np.float64(0.5)) is not None


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(["grid", "cells", "initial_heading"]),
    bad=BAD_CELL,
)
def test_bad_inputs__heading_sequence_and_count(kind, arg, bad):
    category, value = _cat(bad)
    grid = GRIDS[kind]
    cells = plan_path(RISKS[kind], (0, 0), (2, 3)).cells
    kwargs = {"grid": grid, "cells": cells, "initial_heading": None}
    kwargs[arg] = value
    outcome(
        "count_heading_changes",
        category,
        lambda: count_heading_changes(**kwargs),
        arg,
        lambda n: (isinstance(n, int) and n >= 0) or pytest.fail(repr(n)),
    )
    if arg != "initial_heading":
        kw = {"grid": kwargs["grid"], "cells": kwargs["cells"]}
        outcome(
            "heading_sequence",
            category,
            lambda: heading_sequence(**kw),
            arg,
            lambda h: np.asarray(h).ndim == 1 or pytest.fail(repr(h)),
        )


# ------------------------------------------------------------------------------ paths, refinement
@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(["risk", "cells", "c", "labels"]),
    bad=BAD_CELL,
)
def test_bad_inputs__path_from_cells(kind, arg, bad):
    category, value = _cat(bad)
    kwargs = {
        "risk": RISKS[kind],
        "cells": plan_path(RISKS[kind], (0, 0), (2, 3)).cells,
        "c": 0.0,
        "labels": None,
    }
    kwargs[arg] = value
    outcome("path_from_cells", category, lambda: path_from_cells(**kwargs), arg, _path)


@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    fn=st.sampled_from(["refine_path", "polygonal_path"]),
    arg=st.sampled_from(["grid", "cells", "r_min", "origin_point", "target_point", "on_violation"]),
    bad=BAD_CELL,
)
def test_bad_inputs__refine_and_polygon(kind, fn, arg, bad):
    category, value = _cat(bad)
    grid = GRIDS[kind]
    cells = plan_path(RISKS[kind], (0, 0), (2, 3)).cells
    if fn == "polygonal_path":
        if arg in ("r_min", "on_violation"):
            arg = "cells"
        kwargs = {"grid": grid, "cells": cells, "origin_point": None, "target_point": None}
        kwargs[arg] = value
        outcome(
            "polygonal_path",
            category,
            lambda: polygonal_path(**kwargs),
            arg,
            lambda p: np.all(np.isfinite(p)) or pytest.fail(repr(p)),
        )
        return
    kwargs = {
        "grid": grid,
        "path_or_cells": cells,
        "r_min": 0.1 * grid.cell_size,
        "origin_point": None,
        "target_point": None,
        "on_violation": "flag",
    }
    name = "path_or_cells" if arg == "cells" else arg
    kwargs[name] = value
    # a bad channel is named by its Path field, "cells"
    names = [name, "cells"] if name == "path_or_cells" else name
    outcome(
        "refine_path",
        category,
        lambda: refine_path(**kwargs),
        names,
        lambda r: np.isfinite(r.length) or pytest.fail(repr(r)),
    )


@FAST
@given(kind=st.sampled_from(sorted(GRIDS)), arg=st.sampled_from(["grid", "max_turn"]), bad=BAD)
def test_bad_inputs__max_r_min(kind, arg, bad):
    category, value = bad
    kwargs = {"grid": GRIDS[kind], "max_turn": None}
    kwargs[arg] = value
    outcome(
        "max_r_min",
        category,
        lambda: max_r_min(**kwargs),
        arg,
        lambda r: r >= 0 or pytest.fail(repr(r)),
    )


# ------------------------------------------------------------------------------ distributed
@FAST
@given(
    kind=st.sampled_from(sorted(GRIDS)),
    arg=st.sampled_from(
        [
            "risk",
            "target",
            "c",
            "changes",
            "seed",
            "delay",
            "wake_delay",
            "sample_dt",
            "max_events",
            "strict",
            "change_time",
            "change_cells",
            "change_p_kill",
        ]
    ),
    bad=BAD_CELL,
)
def test_bad_inputs__simulate_async_bellman_ford(kind, arg, bad):
    category, value = _cat(bad)
    kwargs = {
        "risk": RISKS[kind],
        "target": (2, 3),
        "c": 0.1,
        "changes": (),
        "seed": 0,
        "max_events": 20_000,
    }
    name = arg
    if arg.startswith("change_"):
        ch = {"time": 1.0, "cells": [0], "p_kill": [0.5]}
        field = arg.removeprefix("change_")
        ch[field] = value
        kwargs["changes"] = [MapChange(**ch)]
        name = ["changes", field]
    else:
        kwargs[arg] = value

    def check(res):
        assert res is not None

    outcome(
        "simulate_async_bellman_ford",
        category,
        lambda: simulate_async_bellman_ford(**kwargs),
        name,
        check,
    )


@pytest.mark.parametrize(
    "value",
    [("0.5", "1.5"), (True, 2.0), (0.5, 1.5 + 2j), np.array([0.5 + 1j, 1.5]), np.array([1 + 2j])],
)
def test_bad_inputs__async_delays_are_pairs_of_real_numbers(value):
    # float() parsed "0.5", took True for 1.0 and dropped an imaginary part (a ComplexWarning)
    with pytest.raises(
        ValueError, match=r"^delay(\[[01]\])?=.* (is not a real number|is not a \(low, high\))"
    ):
        simulate_async_bellman_ford(RISKS["square8"], 11, delay=value)


@pytest.mark.parametrize("value", ["0.5", True, np.bool_(True), 1 + 0j, np.complex128(0.5)])
@pytest.mark.parametrize("arg", ["wake_delay", "sample_dt"])
def test_bad_inputs__async_times_are_real_numbers(arg, value):
    with pytest.raises(ValueError, match=rf"^{arg}=.* is not a real number"):
        simulate_async_bellman_ford(RISKS["square8"], 11, **{arg: value})


def test_bad_inputs__planners_summary():
    print("\n" + summary())
    assert sum(COUNTS.values()) > 0


@pytest.mark.parametrize("c", ["0.1", True, np.bool_(False), b"1", 1j, [0.1]])
def test_bad_inputs__c_is_a_real_number_not_a_string_or_bool(c):
    # "0.1" and True once planned as 0.1 and 1.0
    risk = RISKS["square8"]
    with pytest.raises(ValueError, match=r"^c=.* is not a number"):
        plan_path(risk, (0, 0), (2, 3), c=c)
    assert plan_path(risk, (0, 0), (2, 3), c=np.float32(0.1)).cost > 0.0


@pytest.mark.parametrize("values", [[0.5 + 0.7j], [True], ["0.5"], np.array([0.5], dtype=object)])
@pytest.mark.parametrize("method", ["update", "update_penalty"])
def test_bad_inputs__dstar_lite_values_are_real_numbers(method, values):
    # a complex value once lost its imaginary part (0.5 + 0.7j planned as 0.5, with only a
    # ComplexWarning), and a string was parsed
    d = DStarLite(RISKS["square8"], (2, 3))
    d.plan((0, 0))
    name = "p_kill" if method == "update" else "penalty"
    with pytest.raises(ValueError, match=rf"^{name}=.* is not real numbers"):
        getattr(d, method)([1], values)
    getattr(d, method)([1], [0.5])
    assert d.plan((0, 0)).cells[0] == 0
