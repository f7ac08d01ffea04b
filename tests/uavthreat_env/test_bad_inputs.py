"""Property-based bad-input suite of the world layer: grids, risk maps, scenarios, scenario
factories and mission reports. Every public constructor and function gets wrong types, NaN and
infinities, out-of-range and huge values and wrong shapes (``bad_inputs_cases.BAD``) in one
argument at a time; each call must return a correct result or raise a ``ValueError`` naming the
argument, within the hypothesis deadline (so no hang and no allocation for huge sizes)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env.grid import MAX_CELLS, Grid, HexGrid, SquareGrid, grid_from_spec
from uavthreat_env.report import MissionReport, combine_reports, wilson_interval
from uavthreat_env.risk import (
    RiskMap,
    as_cell_probabilities,
    check_risk_map,
    exposure,
    occupancy_posterior,
    survival_probability,
)
from uavthreat_env.scenario import MapEvent, Scenario
from uavthreat_env.scenarios import BUILTIN_SCENARIOS, make_scenario

from .bad_inputs_cases import BAD, HUGE_INTS, outcome

FAST = settings(max_examples=examples(100), deadline=None)

GRIDS = {
    "square8": SquareGrid(3, 4),
    "square4": SquareGrid(3, 4, connectivity=4),
    "hex": HexGrid(3, 4),
}


def _is_probabilities(arr) -> None:
    a = np.asarray(arr)
    assert a.dtype == np.float64 and np.all((a >= 0) & (a <= 1)), a


# ------------------------------------------------------------------------------- grids
@FAST
@given(
    kind=st.sampled_from(["square", "hex"]),
    arg=st.sampled_from(["rows", "cols", "connectivity", "cell_size"]),
    bad=BAD,
)
def test_bad_inputs__grid_constructors(kind, arg, bad):
    category, value = bad
    args = {"rows": 3, "cols": 4, "cell_size": 1.0}
    if kind == "square":
        args["connectivity"] = 8
    elif arg == "connectivity":
        arg = "cell_size"
    args[arg] = value
    cls = SquareGrid if kind == "square" else HexGrid

    def check(g):
        assert isinstance(g, Grid) and 2 <= g.n_cells <= MAX_CELLS
        assert g.neighbors.shape == (g.n_cells, g.max_degree)

    outcome(f"{cls.__name__}()", category, lambda: cls(**args), arg, check)


@settings(max_examples=examples(30), deadline=None)
@given(rows=st.sampled_from(HUGE_INTS[:5]), cols=st.sampled_from([1, 2, 10**5, 10**9]))
def test_bad_inputs__huge_grids_are_refused_before_allocating(rows, cols):
    for cls in (SquareGrid, HexGrid):
        with pytest.raises(ValueError, match="rows") as err:
            cls(rows, cols)
        assert "MAX_CELLS" in str(err.value)
    with pytest.raises(ValueError, match="rows"):
        make_scenario("random-areas", rows=rows, cols=cols)


_GRID_METHODS = {
    # method: (positional arguments with one replaced, names the message may use per position)
    "index": ((1, 2), ("cell", "cell")),
    "row_col": ((5,), ("cell",)),
    "check_cell": (("where", 5), (None, "where")),
    "cell_of": (("where", (1, 2)), (None, "where")),
    "endpoints": (((0, 0), (2, 3)), ("origin", "target")),
    "neighbor": ((5, 1), ("cell", "direction")),
    "direction_between": ((5, 6), ("a=", "b=")),
    "center_of": (([0, 5],), ("cells",)),
    "adjacent": (([0, 5], [1, 6]), ("a ", "b ")),
    "distance": ((0, 5), ("a=", "b=")),
    "locate": (([[0.5, 0.5]],), ("points",)),
    "cell_polygon": ((5,), ("cell",)),
    "as_image": ((np.zeros(12),), ("values",)),
}


@settings(max_examples=examples(600), deadline=None)
@given(
    grid=st.sampled_from(sorted(GRIDS)),
    method=st.sampled_from(sorted(_GRID_METHODS)),
    position=st.integers(0, 1),
    bad=BAD,
)
def test_bad_inputs__grid_methods(grid, method, position, bad):
    category, value = bad
    g = GRIDS[grid]
    args, names = _GRID_METHODS[method]
    position = min(position, len(args) - 1)
    if names[position] is None:  # the name argument of check_cell / cell_of
        position = 1
    args = list(args)
    args[position] = value
    name = names[position]
    outcome(
        f"Grid.{method}",
        category,
        lambda: getattr(g, method)(*args),
        [name, name.strip("= "), "cells", "(row, col)"],
    )


@FAST
@given(key=st.sampled_from(["kind", "rows", "cols", "connectivity", "cell_size", "extra"]), bad=BAD)
def test_bad_inputs__grid_from_spec(key, bad):
    category, value = bad
    spec = {"kind": "square", "rows": 3, "cols": 4, "connectivity": 8, "cell_size": 1.0}
    spec[key] = value
    outcome("grid_from_spec", category, lambda: grid_from_spec(spec), [key, "grid"])
    outcome("grid_from_spec", category, lambda: grid_from_spec(value), ["grid spec", "kind"])


# -------------------------------------------------------------------------- risk maps
_RISK_FIELDS = [
    "p_occupied",
    "p_detect_given_threat",
    "p_detect_given_clear",
    "p_kill_given_detect",
]


@FAST
@given(arg=st.sampled_from(["readings", "prior"]), bad=BAD)
def test_bad_inputs__occupancy_posterior(arg, bad):
    category, value = bad
    args = {"readings": [[0.8, 0.5], [0.7, 0.2]], "prior": 0.5, arg: value}

    def check(post):
        _is_probabilities(post)

    outcome("occupancy_posterior", category, lambda: occupancy_posterior(**args), arg, check)


@FAST
@given(arg=st.sampled_from(["grid"] + _RISK_FIELDS), bad=BAD, grid=st.sampled_from(sorted(GRIDS)))
def test_bad_inputs__risk_map_constructor(arg, bad, grid):
    category, value = bad
    args = {"grid": GRIDS[grid], **dict.fromkeys(_RISK_FIELDS, 0.5), arg: value}

    def check(risk):
        for f in _RISK_FIELDS:
            _is_probabilities(getattr(risk, f))
        _is_probabilities(risk.p_kill)

    outcome("RiskMap()", category, lambda: RiskMap(**args), arg, check)
    if arg != "grid":
        outcome(
            "RiskMap.replace",
            category,
            lambda: RiskMap(GRIDS[grid], 0.5, 0.5, 0.5, 0.5).replace(**{arg: value}),
            arg,
            check,
        )


@FAST
@given(arg=st.sampled_from(["grid", "p_kill", "model"]), bad=BAD)
def test_bad_inputs__risk_map_from_kill_probability(arg, bad):
    category, value = bad
    args = {"grid": GRIDS["hex"], "p_kill": 0.2, "model": "latent", arg: value}

    def check(risk):
        _is_probabilities(risk.p_kill)

    outcome(
        "RiskMap.from_kill_probability",
        category,
        lambda: RiskMap.from_kill_probability(**args),
        arg,
        check,
    )


@settings(max_examples=examples(100), deadline=None)
@given(
    method=st.sampled_from(["survival", "with_p_kill:cells", "with_p_kill:p_kill", "replace:key"]),
    bad=BAD,
)
def test_bad_inputs__risk_map_methods(method, bad):
    category, value = bad
    risk = RiskMap.from_kill_probability(GRIDS["square8"], np.linspace(0, 0.5, 12))
    if method == "survival":
        call, name = (lambda: risk.survival(value)), "cells"
    elif method == "with_p_kill:cells":
        call, name = (lambda: risk.with_p_kill(value, 0.3)), "cells"
    elif method == "with_p_kill:p_kill":
        call, name = (lambda: risk.with_p_kill([1, 2], value)), "p_kill"
    else:
        key = value if isinstance(value, str) else "p_occupied"
        call, name = (lambda: risk.replace(**{key: value})), [key, "replace"]

    def check(result):
        if isinstance(result, float):
            assert 0.0 <= result <= 1.0
        else:
            _is_probabilities(result.p_kill)

    outcome(f"RiskMap.{method.split(':')[0]}", category, call, name, check)


@FAST
@given(
    fn=st.sampled_from(["as_cell_probabilities", "survival_probability", "exposure", "check"]),
    bad=BAD,
)
def test_bad_inputs__risk_functions(fn, bad):
    category, value = bad
    g = GRIDS["square4"]
    if fn == "as_cell_probabilities":
        outcome(fn, category, lambda: as_cell_probabilities("p", value, g), "p", _is_probabilities)
    elif fn == "survival_probability":

        def check(s):
            assert 0.0 <= s <= 1.0

        outcome(fn, category, lambda: survival_probability(value), "p_kill_of_cells", check)
    elif fn == "exposure":

        def check(w):
            assert np.all(np.asarray(w) >= 0)

        outcome(fn, category, lambda: exposure(value), "p_kill", check)
    else:
        outcome("check_risk_map", category, lambda: check_risk_map(value, "risk"), "risk")


# --------------------------------------------------------------------------- scenarios
_SC_GRID = SquareGrid(4, 5)
_SC_RISK = RiskMap.from_kill_probability(_SC_GRID, 0.1)
_SCENARIO_ARGS = {
    "grid": _SC_GRID,
    "risk": _SC_RISK,
    "origin": (3, 4),
    "target": (0, 0),
    "n_uavs": 2,
    "time_limit": 30,
    "name": "t",
    "events": (),
    "threat_speed": 0.0,
    "patrols": (),
}


@settings(max_examples=examples(120), deadline=None)
@given(arg=st.sampled_from(sorted(_SCENARIO_ARGS)), bad=BAD)
def test_bad_inputs__scenario(arg, bad):
    category, value = bad
    args = {**_SCENARIO_ARGS, arg: value}

    def check(sc):
        assert isinstance(sc, Scenario) and sc.origin_cell != sc.target_cell

    names = [arg, "cell", "MapEvent"] if arg in ("origin", "target", "events") else [arg]
    outcome("Scenario()", category, lambda: Scenario(**args), names, check)
    base = Scenario(**_SCENARIO_ARGS)
    outcome("Scenario.replace", category, lambda: base.replace(**{arg: value}), names, check)


@FAST
@given(arg=st.sampled_from(["risk", "step", "uav", "cell"]), bad=BAD)
def test_bad_inputs__map_event(arg, bad):
    category, value = bad
    args = {"risk": _SC_RISK, "step": 3, "uav": 0, "cell": None, arg: value}
    if arg == "cell":
        args["step"] = None
    names = [arg, "trigger", "step=", "cell="]
    outcome("MapEvent()", category, lambda: MapEvent(**args), names)


def _factory_params() -> list[tuple[str, str]]:
    out = []
    for name, factory in BUILTIN_SCENARIOS.items():
        for p in inspect.signature(factory).parameters:
            out.append((name, p))
    return out


@settings(max_examples=examples(500), deadline=None)
@given(case=st.sampled_from(_factory_params()), bad=BAD)
def test_bad_inputs__scenario_factories(case, bad):
    """Every registered scenario, through make_scenario, with one wrong keyword argument."""
    name, param = case
    category, value = bad

    def check(sc):
        assert isinstance(sc, Scenario)
        _is_probabilities(sc.risk.p_kill)

    names = [param]
    if param in ("rows", "cols"):
        names += ["grid", "band_rows", "single cell", "k="]  # a valid size may fail another check
    if param == "report_cell":
        names += ["origin"]
    outcome(
        f"make_scenario({name!r})",
        category,
        lambda: make_scenario(name, **{param: value}),
        names,
        check,
    )


@FAST
@given(bad=BAD)
def test_bad_inputs__make_scenario_name_and_unknown_keywords(bad):
    category, value = bad
    outcome("make_scenario(name)", category, lambda: make_scenario(value), ["scenario", "path"])
    key = value if isinstance(value, str) and value.isidentifier() else "nope"
    outcome(
        "make_scenario(**unknown)",
        category,
        lambda: make_scenario("tiny", **{key: 1}),
        [key, "parameter"],
    )


# ----------------------------------------------------------------------------- reports
@FAST
@given(arg=st.sampled_from(["successes", "n", "confidence"]), bad=BAD)
def test_bad_inputs__wilson_interval(arg, bad):
    category, value = bad
    args = {"successes": 3, "n": 10, "confidence": 0.95, arg: value}

    def check(iv):
        lo, hi = iv
        assert 0.0 <= lo <= hi <= 1.0

    outcome("wilson_interval", category, lambda: wilson_interval(**args), arg, check)


_REPORT_ARGS = {
    "distribution": [0.25, 0.75],
    "episodes": 4,
    "counts": [1, 3],
    "mean_flight_time": 2.0,
    "mean_exposure": 0.1,
    "method": "monte-carlo",
    "seed": 0,
    "chunk_size": 4,
    "extra": {},
}


@settings(max_examples=examples(120), deadline=None)
@given(arg=st.sampled_from(sorted(_REPORT_ARGS)), bad=BAD)
def test_bad_inputs__mission_report(arg, bad):
    category, value = bad
    args = {**_REPORT_ARGS, arg: value}

    def check(rep):
        d = rep.to_dict()
        assert abs(sum(d["distribution"]) - 1.0) < 1e-6
        assert rep.counts.shape == rep.distribution.shape and rep.counts.min() >= 0
        if rep.episodes:
            assert rep.counts.sum() == rep.episodes

    names = [arg, "counts"] if arg in ("distribution", "episodes") else [arg]
    outcome("MissionReport()", category, lambda: MissionReport(**args), names, check)


@FAST
@given(
    method=st.sampled_from(["p_at_least", "interval:k", "interval:confidence", "combine"]), bad=BAD
)
def test_bad_inputs__mission_report_methods(method, bad):
    category, value = bad
    rep = MissionReport(**_REPORT_ARGS)
    if method == "p_at_least":
        outcome("MissionReport.p_at_least", category, lambda: rep.p_at_least(value), "k")
    elif method == "interval:k":
        outcome("MissionReport.interval", category, lambda: rep.interval(value), "k")
    elif method == "interval:confidence":
        outcome("MissionReport.interval", category, lambda: rep.interval(1, value), "confidence")
    else:
        outcome("combine_reports", category, lambda: combine_reports(value), "reports")
        outcome("combine_reports", category, lambda: combine_reports([rep, value]), "reports")


# ------------------------------------------- the defects the suite found, pinned one by one
def _tiny_report(**changes):
    return MissionReport(**{**_REPORT_ARGS, **changes})


@pytest.mark.parametrize(
    ("call", "name"),
    [
        # (before the fix: the exception it raised)
        (lambda: GRIDS["hex"].adjacent([2**63], [0]), "a"),  # OverflowError
        (lambda: RiskMap.from_kill_probability(GRIDS["hex"], 0.1).survival(2**63), "cells"),
        (lambda: grid_from_spec({"kind": np.zeros(3), "rows": 2, "cols": 2}), "kind"),  # ambiguous
        (lambda: occupancy_posterior([[0.5, 0.5]], np.empty(0)), "prior"),  # broadcast error
        (lambda: RiskMap.from_kill_probability(None, 0.1), "grid"),  # AttributeError
        (lambda: GRIDS["square8"].as_image([[0, 1], [2]]), "values"),  # ragged list
        (lambda: GRIDS["square8"].center_of([0.5, 1.5]), "cells"),  # truncated silently
        (lambda: GRIDS["square8"].adjacent([0.0], [1.0]), "a"),  # truncated silently
        (lambda: GRIDS["square8"].locate("ab"), "points"),  # ValueError without the name
        (lambda: GRIDS["square8"].locate([1.0, 2.0, 3.0]), "points"),  # reshape error
        (lambda: Scenario(**{**_SCENARIO_ARGS, "events": np.array(3.5)}), "events"),  # TypeError
        (lambda: Scenario(**{**_SCENARIO_ARGS, "events": None}), "events"),  # TypeError
        (lambda: Scenario(**{**_SCENARIO_ARGS, "patrols": 5}), "patrols"),  # TypeError
        (lambda: Scenario(**{**_SCENARIO_ARGS, "name": None}), "name"),  # accepted
        (lambda: make_scenario("random-areas", origin=5.5), "origin"),  # TypeError
        (lambda: make_scenario("random-areas", walls="no"), "walls"),  # truthy: walls drawn
        (lambda: make_scenario("random-areas", k=10**9), "k"),  # a 10**9-area loop
        (lambda: make_scenario(["tiny"]), "scenario"),  # TypeError: unhashable
        (lambda: _tiny_report(distribution="abc"), "distribution"),  # ValueError without name
        (lambda: _tiny_report(distribution=[0.5, np.nan]), "distribution"),  # accepted
        (lambda: _tiny_report(counts=None), "counts"),  # accepted, counts 0 for 4 episodes
        (lambda: _tiny_report(counts=[1.5, 2.5]), "counts"),  # truncated
        (lambda: _tiny_report(episodes=-3), "episodes"),  # accepted
        (lambda: combine_reports([_tiny_report(), 3]), "reports"),  # AttributeError
        (lambda: survival_probability(["a"]), "p_kill_of_cells"),  # ValueError without name
        (lambda: exposure([1.5]), "p_kill"),  # nan returned
    ],
)
def test_bad_inputs__found_defects_stay_fixed(call, name):
    with pytest.raises(ValueError, match=name):
        call()
