"""The asynchronous distributed Bellman-Ford simulation of §5.2."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planners.distributed as distributed_module
from planners import cost_to_go, link_weights
from planners.distributed import (
    AsyncBellmanFordResult,
    MapChange,
    simulate_async_bellman_ford,
)
from tests.fuzzing import examples
from tests.oracles import oracle_cost_to_go
from uavthreat_env import HexGrid, RiskMap, SquareGrid

GRID_KINDS = ["square4", "square8", "hex"]


def make_grid(kind: str, rows: int, cols: int):
    if kind == "hex":
        return HexGrid(rows, cols)
    return SquareGrid(rows, cols, connectivity=4 if kind == "square4" else 8)


@st.composite
def schedules(draw):
    """A small map (zero-risk plateaus, no walls) and a schedule of rises and falls mid-run."""
    kind = draw(st.sampled_from(GRID_KINDS))
    rows, cols = draw(st.integers(2, 7)), draw(st.integers(2, 7))
    grid = make_grid(kind, rows, cols)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = grid.n_cells
    p = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, 0.9, n))
    changes = []
    t = 0.0
    for _ in range(draw(st.integers(1, 4))):
        t += float(rng.uniform(0.0, 8.0))  # often before the previous change has settled
        cells = rng.choice(n, int(rng.integers(1, max(2, n // 3))), replace=False)
        changes.append(MapChange(t, cells, rng.choice([0.0, 0.2, 0.6, 0.95], cells.size)))
    target = int(rng.integers(n))
    c = draw(st.sampled_from([0.05, 0.1, 1.0]))
    seed = draw(st.integers(0, 1000))
    return RiskMap.from_kill_probability(grid, p), target, c, changes, seed


@settings(max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(schedules())
def test_distributed__converges_to_the_cold_solution_despite_changes_mid_run(case):
    risk, target, c, changes, seed = case
    result = simulate_async_bellman_ford(risk, target, c, changes, seed=seed)
    final = risk
    for ch in changes:
        final = final.with_p_kill(ch.cells, ch.p_kill)
    w = link_weights(final, c)
    oracle = oracle_cost_to_go(final.grid, w, target)
    np.testing.assert_allclose(result.labels, oracle, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(result.reference, cost_to_go(final.grid, w, target).distance)
    assert result.converged
    assert result.trace_wrong[-1] == 0 and result.trace_max_error[-1] == 0.0
    assert result.converge_time >= 0.0 and result.messages > 0 and result.updates > 0
    assert result.messages_after_last_change <= result.messages


def test_distributed__counts_on_a_line_with_fixed_delays():
    """1 x N, unit delays, immediate updates: one hop per time unit, each label set once."""
    n = 7
    risk = RiskMap.from_kill_probability(SquareGrid(1, n, connectivity=4), 0.0)
    r = simulate_async_bellman_ford(risk, 0, c=0.5, delay=(1.0, 1.0), wake_delay=0.0)
    assert r.converged
    np.testing.assert_allclose(r.labels, 0.5 * np.arange(n))
    assert r.converge_time == n - 1
    assert r.messages == 2 * (n - 1)  # every node sends its one label to its neighbours
    assert r.updates == 2 * n - 1  # the target's start, then one wake-up per message received


def test_distributed__reproducible_from_a_seed():
    risk = RiskMap.from_kill_probability(HexGrid(6, 8), np.linspace(0, 0.8, 48))
    ch = [MapChange(3.0, [10, 11, 12], 0.9), MapChange(9.0, [11], 0.0)]
    a = simulate_async_bellman_ford(risk, 0, 0.1, ch, seed=4)
    b = simulate_async_bellman_ford(risk, 0, 0.1, ch, seed=np.random.default_rng(4))
    other = simulate_async_bellman_ford(risk, 0, 0.1, ch, seed=5)
    assert (a.messages, a.updates, a.converge_time) == (b.messages, b.updates, b.converge_time)
    np.testing.assert_array_equal(a.trace_wrong, b.trace_wrong)
    assert (a.messages, a.converge_time) != (other.messages, other.converge_time)
    np.testing.assert_allclose(a.labels, other.labels)  # different runs, same answer


def test_distributed__zero_risk_plateaus_with_c_zero_converge_after_falls():
    """From D^0 = inf labels only fall, so zero-length cycles (c = 0) do no harm."""
    grid = SquareGrid(6, 6)
    p = np.zeros(grid.n_cells)
    p[14:22] = 0.7
    risk = RiskMap.from_kill_probability(grid, p)
    r = simulate_async_bellman_ford(
        risk, 0, c=0.0, changes=[MapChange(4.0, np.arange(14, 18), 0.1)], seed=2
    )
    assert r.converged
    final = risk.with_p_kill(np.arange(14, 18), 0.1)
    np.testing.assert_allclose(
        r.labels, oracle_cost_to_go(grid, link_weights(final, 0.0), 0), atol=1e-12
    )


def test_distributed__rise_with_c_zero_is_refused_and_can_stall():
    """Assumption i) of §5.2: a zero-length cycle keeps labels a rise made too low."""
    risk = RiskMap.from_kill_probability(SquareGrid(1, 4, connectivity=4), 0.0)
    rise = [MapChange(50.0, [1], 0.5)]
    with pytest.raises(ValueError, match="c=0"):
        simulate_async_bellman_ford(risk, 0, c=0.0, changes=rise)
    stalled = simulate_async_bellman_ford(risk, 0, c=0.0, changes=rise, strict=False)
    assert not stalled.converged
    np.testing.assert_array_equal(
        stalled.labels, [0.0, 0.0, 0.0, 0.0]
    )  # cells 2, 3 prop each other up
    assert stalled.reference[2] == pytest.approx(-math.log(0.5))
    fine = simulate_async_bellman_ford(risk, 0, c=0.01, changes=rise)
    assert fine.converged  # with c > 0 the too-low labels count up to the right values
    assert fine.labels[3] == pytest.approx(-math.log(0.5) + 0.03)


def test_distributed__cutting_cells_off_is_refused_and_counts_to_infinity():
    grid = SquareGrid(1, 5, connectivity=4)
    risk = RiskMap.from_kill_probability(grid, 0.0)
    wall = [MapChange(20.0, [2], 1.0)]  # cells 3 and 4 lose their route to the target 0
    with pytest.raises(ValueError, match="cuts cell \\(0, 3\\) off"):
        simulate_async_bellman_ford(risk, 0, c=0.1, changes=wall)
    with pytest.raises(RuntimeError, match="max_events"):
        simulate_async_bellman_ford(risk, 0, c=0.1, changes=wall, strict=False, max_events=20_000)
    # an isolated cell just gets inf, which is allowed
    alone = simulate_async_bellman_ford(risk, 0, c=0.1, changes=[MapChange(20.0, [3], 1.0)])
    assert alone.converged and math.isinf(alone.labels[4])


def test_distributed__long_trace_is_thinned_not_cut():
    risk = RiskMap.from_kill_probability(SquareGrid(10, 10), 0.2)
    r = simulate_async_bellman_ford(risk, 0, 0.1, seed=1, sample_dt=1e-3)
    assert len(r.trace_time) <= 4096
    assert r.trace_time[-1] >= r.converge_time
    assert np.all(np.diff(r.trace_time) > 0)


def test_distributed__docstring_example_runs():
    result = doctest.testmod(distributed_module, verbose=False)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"risk": [0.1]}, "risk="),
        ({"target": (9, 9)}, "target=\\(9, 9\\)"),
        ({"c": -0.1}, "c=-0.1"),
        ({"delay": (2.0, 1.0)}, "delay=\\(2.0, 1.0\\)"),
        ({"delay": 1.0}, "delay=1.0"),
        ({"wake_delay": -1.0}, "wake_delay=-1.0"),
        ({"sample_dt": 0.0}, "sample_dt=0.0"),
        ({"max_events": 0}, "max_events=0"),
        ({"seed": "s"}, "seed='s'"),
        ({"changes": "now"}, "changes='now'"),
        ({"changes": [(1.0, [0], 0.5)]}, "changes\\[0\\]="),
        ({"changes": [MapChange(-1.0, [0], 0.5)]}, "time=-1.0"),
        (
            {"changes": [MapChange(2.0, [0], 0.5), MapChange(1.0, [0], 0.5)]},
            "changes\\[1\\].time=1.0",
        ),
        ({"changes": [MapChange(1.0, [99], 0.5)]}, "outside"),
        ({"changes": [MapChange(1.0, [0.5], 0.5)]}, "cells has entries of type float64"),
        ({"changes": [MapChange(1.0, [1], 1.5)]}, r"changes\[0\].p_kill has entry 1.5 outside"),
        ({"changes": [MapChange(1.0, [1], 0.5 + 1j)]}, r"p_kill has dtype complex128"),
        ({"changes": [MapChange("1.0", [1], 0.5)]}, r"changes\[0\].time='1.0' is not a real"),
        ({"changes": [MapChange(True, [1], 0.5)]}, r"changes\[0\].time=True is not a real"),
        ({"changes": [MapChange(1.0, [1, 2], [0.1, 0.2, 0.3])]}, "does not fit"),
    ],
)
def test_distributed__bad_input_is_named(kwargs, match):
    args = {"risk": RiskMap.from_kill_probability(SquareGrid(3, 3), 0.1), "target": 0} | kwargs
    with pytest.raises(ValueError, match=match):
        simulate_async_bellman_ford(**args)


def test_distributed__result_type():
    r = simulate_async_bellman_ford(RiskMap.from_kill_probability(SquareGrid(2, 2), 0.0), 3, 0.1)
    assert isinstance(r, AsyncBellmanFordResult)
    assert "messages=" in repr(r) and "labels" not in repr(r)
