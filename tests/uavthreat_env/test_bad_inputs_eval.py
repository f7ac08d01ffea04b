"""Property-based bad-input suite of the evaluations and the scenario files: exact_outcome,
exact_report, conditional_presence, monte_carlo, chunk sizing, save_scenario and load_scenario.
One argument at a time gets a wrong value (``bad_inputs_cases.BAD`` and path-specific ones);
each call returns a correct result or raises a ``ValueError`` naming the argument, within the
hypothesis deadline, and a refused save leaves no file behind."""

from __future__ import annotations

import os
import tempfile

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env.evaluation import (
    chunk_for_budget,
    conditional_presence,
    episode_state_bytes,
    exact_outcome,
    exact_report,
    monte_carlo,
)
from uavthreat_env.grid import SquareGrid
from uavthreat_env.risk import RiskMap
from uavthreat_env.scenarios import load_scenario, save_scenario, tiny

from .bad_inputs_cases import BAD, outcome

GRID = SquareGrid(3, 3)
RISK = RiskMap.from_kill_probability(GRID, np.linspace(0.0, 0.4, 9))
GOOD_PATHS = [[0, 4, 8], [0, 1, 5, 8]]
# load the compiled kernels once, so the first example does not pay for it within the deadline
conditional_presence(RISK, GOOD_PATHS, 1)
monte_carlo(RISK, GOOD_PATHS, 10, seed=0, progress=False)

# wrong paths beyond the generic BAD values: floats, off-grid ids, non-adjacent moves, one
# path not wrapped in a list, nesting, bools, huge ids, empty paths
BAD_PATHS = st.one_of(
    BAD,
    st.tuples(
        st.just("paths"),
        st.sampled_from(
            [
                [[0, 1.5, 8]],
                [[0.0, 4.0, 8.0]],
                [[0, 4, 80]],
                [[0, -1, 8]],
                [[0, 8]],
                [0, 4, 8],
                [[[0, 4, 8]]],
                [[True, False]],
                [np.array([0.0, 4.0, 8.0])],
                [[0, 2**70, 8]],
                [[0, 2**63, 8]],
                [],
                [[]],
                [[0]],
                [[0, 4, 8], "048"],
                [{"cells": [0, 4, 8]}],
                [[0, 4, 8]] * 30,
            ]
        ),
    ),
)


def _is_distribution(d) -> None:
    d = np.asarray(d)
    assert d.ndim == 1 and np.all(d >= 0) and abs(d.sum() - 1.0) < 1e-9, d


# ---------------------------------------------------------------------- exact evaluation
@settings(max_examples=examples(300), deadline=None)
@given(
    fn=st.sampled_from(["exact_outcome", "exact_report", "conditional_presence"]),
    arg=st.sampled_from(["risk", "paths", "arrivals"]),
    bad=BAD_PATHS,
)
def test_bad_inputs__exact_evaluation(fn, arg, bad):
    category, value = bad
    if arg == "arrivals" and fn != "conditional_presence":
        arg = "paths"
    args = {"risk": RISK, "paths": GOOD_PATHS, arg: value}
    if fn == "exact_outcome":
        call, check = (lambda: exact_outcome(**args)), _is_distribution
    elif fn == "exact_report":
        call = lambda: exact_report(**args)  # noqa: E731

        def check(rep):
            _is_distribution(rep.distribution)
            assert rep.mean_flight_time >= 0 and rep.mean_exposure >= 0

    else:
        args.setdefault("arrivals", 1)
        args[arg] = value
        call = lambda: conditional_presence(**args)  # noqa: E731

        def check(post):
            assert np.all((post >= 0) & (post <= 1))

    outcome(fn, category, call, arg, check)


# --------------------------------------------------------------------------- Monte Carlo
_MC_ARGS = {
    "risk_or_scenario": RISK,
    "paths": GOOD_PATHS,
    "episodes": 50,
    "seed": 0,
    "chunk_size": 16,
    "progress": False,
    "max_cycles": None,
    "memory_budget": 2**20,
}


@settings(max_examples=examples(300), deadline=None)
@given(arg=st.sampled_from(sorted(_MC_ARGS)), bad=BAD_PATHS)
def test_bad_inputs__monte_carlo(arg, bad):
    category, value = bad
    if arg == "episodes" and isinstance(value, int) and value > 10**4:
        # a huge episode count is a long run, not a bad input: it is not capped
        value = -value
    args = {**_MC_ARGS, arg: value}

    def check(rep):
        assert rep.counts.sum() == rep.episodes
        _is_distribution(rep.distribution)

    names = [arg, "scenario"] if arg == "risk_or_scenario" else [arg]
    outcome("monte_carlo", category, lambda: monte_carlo(**args), names, check)


@settings(max_examples=examples(80), deadline=None)
@given(
    arg=st.sampled_from(["n_cells", "n_uavs", "memory_budget", "n_events", "cap"]),
    bad=BAD,
)
def test_bad_inputs__chunk_sizing(arg, bad):
    category, value = bad
    args = {"n_cells": 900, "n_uavs": 2, "memory_budget": 2**20, "n_events": 0, "cap": 4096}
    args[arg] = value

    def check(chunk):
        assert 1 <= chunk <= args["cap"]

    outcome("chunk_for_budget", category, lambda: chunk_for_budget(**args), arg, check)
    if arg in ("n_cells", "n_uavs", "n_events"):
        e_args = {k: args[k] for k in ("n_cells", "n_uavs", "n_events")}
        outcome(
            "episode_state_bytes",
            category,
            lambda: episode_state_bytes(**e_args),
            arg,
            lambda b: b > 0,
        )


# ------------------------------------------------------------------------ scenario files
@settings(max_examples=examples(80), deadline=None)
@given(arg=st.sampled_from(["scenario", "path"]), bad=BAD)
def test_bad_inputs__save_scenario_leaves_no_partial_file(arg, bad):
    category, value = bad
    with tempfile.TemporaryDirectory() as tmp:
        if isinstance(value, str) and value:
            value = os.path.join(tmp, value.lstrip(os.sep))  # a text path stays inside tmp
        target = os.path.join(tmp, "s.npz")
        args = {"scenario": tiny(), "path": target, arg: value}
        result = outcome("save_scenario", category, lambda: save_scenario(**args), arg)
        left = [os.path.relpath(os.path.join(d, f), tmp) for d, _, fs in os.walk(tmp) for f in fs]
        if result == "refused":
            assert left == [], left  # no file, no temporary file
        else:
            assert all(not f.endswith(".tmp") for f in left), left
            (written,) = left
            load_scenario(os.path.join(tmp, written))


@settings(max_examples=examples(60), deadline=None)
@given(bad=BAD)
def test_bad_inputs__load_scenario_path(bad):
    category, value = bad
    outcome("load_scenario", category, lambda: load_scenario(value), ["path", "scenario"])
    outcome(
        "load_scenario(max_cells)",
        category,
        lambda: load_scenario("missing.npz", max_cells=value),
        ["max_cells", "no such file"],
    )
