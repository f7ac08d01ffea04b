"""Flyable paths: the §6.2 refined curve of a heading-feasible plan keeps the
r_min condition and stays inside its channel, over random maps on square-8, square-4 and hex."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planners import plan_heading
from planners.path import NoPathError
from planners.refine import RefinementError, max_turn_for_r_min, refine_path
from tests.fuzzing import examples
from uavthreat_env import HexGrid, RiskMap, SquareGrid

GRIDS = {
    "square-8": lambda r, c, s: SquareGrid(r, c, cell_size=s),
    "square-4": lambda r, c, s: SquareGrid(r, c, connectivity=4, cell_size=s),
    "hex": lambda r, c, s: HexGrid(r, c, cell_size=s),
}


def in_closed_cell(grid, cell: int, pts: np.ndarray, tol: float) -> np.ndarray:
    """Whether each point lies in the closed (convex, counter-clockwise) polygon of ``cell``."""
    poly = grid.cell_polygon(cell)
    edges = np.roll(poly, -1, axis=0) - poly
    rel = pts[:, None, :] - poly[None, :, :]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    return (cross >= -tol).all(axis=1)


def assert_in_channel(grid, cells: np.ndarray, pts: np.ndarray) -> None:
    """Every sample lies in a channel cell: ``grid.locate`` says so, or, for a point on a cell
    boundary that ``locate`` assigns to a neighbour, it lies on a channel cell's closed polygon."""
    channel = set(int(c) for c in cells)
    where = grid.locate(pts)
    out = np.flatnonzero(~np.isin(where, list(channel)))
    tol = 1e-9 * grid.cell_size
    for k in out:
        p = pts[k : k + 1]
        assert any(in_closed_cell(grid, c, p, tol)[0] for c in channel), (
            f"curve point {p[0].tolist()} lies in cell {int(where[k])}, outside the channel"
        )


maps = st.fixed_dictionaries(
    {
        "kind": st.sampled_from(list(GRIDS)),
        "rows": st.integers(3, 8),
        "cols": st.integers(3, 8),
        "cell_size": st.sampled_from([1.0, 2.5]),
        "seed": st.integers(0, 2**32 - 1),
        "c": st.sampled_from([0.0, 0.1]),
        "turn_penalty": st.sampled_from([0.0, 0.2]),
    }
)


def random_map(m: dict):
    grid = GRIDS[m["kind"]](m["rows"], m["cols"], m["cell_size"])
    rng = np.random.default_rng(m["seed"])
    n = grid.n_cells
    p = np.where(rng.random(n) < 0.15, 1.0, np.where(rng.random(n) < 0.4, rng.random(n), 0.0))
    o, t = rng.choice(n, size=2, replace=False)
    p[[o, t]] = 0.0
    return grid, RiskMap.from_kill_probability(grid, p), int(o), int(t)


def check_flyable(grid, plan, r_min: float) -> None:
    cells = plan.path.cells
    curve = refine_path(grid, cells, r_min, on_violation="raise")  # the r_min condition holds
    assert curve.feasible and not curve.violations
    for arc in curve.arcs:
        assert arc.radius == pytest.approx(r_min)
    # curve continuity: consecutive pieces share their end points
    for a, b in zip(curve.segments, curve.segments[1:], strict=False):
        assert np.allclose(a.end, b.start, atol=1e-9 * grid.cell_size)
    pts = curve.sample(grid.cell_size / 40.0)
    assert_in_channel(grid, cells, pts)


@settings(max_examples=examples(60), deadline=None)
@given(m=maps, r_frac=st.floats(0.05, 1.3))
def test_flyable__r_min_plan_refines_inside_its_channel(m, r_frac):
    grid, risk, o, t = random_map(m)
    r_min = r_frac * grid.cell_size  # [m]
    try:
        plan = plan_heading(risk, o, t, c=m["c"], turn_penalty=m["turn_penalty"], r_min=r_min)
    except NoPathError:
        assume(False)
    assume(plan.is_simple)  # refinement takes a channel of distinct cells (§4)
    check_flyable(grid, plan, r_min)


@settings(max_examples=examples(60), deadline=None)
@given(m=maps, r_frac=st.floats(0.05, 1.3))
def test_flyable__max_turn_plan_refines_inside_its_channel(m, r_frac):
    grid, risk, o, t = random_map(m)
    r_min = r_frac * grid.cell_size  # [m]
    max_turn = max_turn_for_r_min(grid, r_min)
    try:
        plan = plan_heading(risk, o, t, c=m["c"], turn_penalty=m["turn_penalty"], max_turn=max_turn)
    except NoPathError:
        assume(False)
    assume(plan.is_simple)
    check_flyable(grid, plan, r_min)


def test_flyable__an_unlimited_plan_is_not_always_flyable():
    """The property is not vacuous: without the turn limit, the same r_min fails to refine."""
    g = SquareGrid(4, 4)
    risk = RiskMap.from_kill_probability(g, 0.0)
    r_min = 1.0  # allows 45° turns only (max_r_min of a 90° edge turn is 0.5 m)
    free = plan_heading(risk, (0, 0), (3, 0), c=1.0)  # straight north: no turn at all
    check_flyable(g, free, r_min)
    corner = [g.index(0, 0), g.index(0, 1), g.index(1, 1)]  # a 90° turn
    with pytest.raises(RefinementError):
        refine_path(g, corner, r_min, on_violation="raise")
    limited = plan_heading(risk, (0, 0), (1, 1), c=1.0, turn_penalty=0.0, r_min=r_min)
    check_flyable(g, limited, r_min)


def test_flyable__channel_check_catches_a_curve_outside():
    """The channel check itself fails on points outside the channel (guards the oracle)."""
    g = HexGrid(4, 4)
    cells = np.array([g.index(0, 0), g.index(0, 1)])
    with pytest.raises(AssertionError, match="outside the channel"):
        assert_in_channel(g, cells, g.center_of([g.index(2, 2)]))
    assert_in_channel(g, cells, g.center_of(cells))
