"""Tests of planners.refine: the §6.1 polygon and its §6.2 smoothing by arcs of radius r_min."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from planners.path import Path
from planners.refine import (
    ArcSegment,
    LineSegment,
    RefinedPath,
    RefinementError,
    allowed_turns,
    check_r_min,
    max_r_min,
    max_turn_for_r_min,
    polygonal_path,
    refine_path,
)
from tests.fuzzing import examples
from uavthreat_env.grid import Grid, HexGrid, SquareGrid

SQ2, SQ3 = math.sqrt(2.0), math.sqrt(3.0)


# ----------------------------------------------------------------------------- helpers
def make_grid(kind: str, rows: int, cols: int, cell_size: float) -> Grid:
    if kind == "hex":
        return HexGrid(rows, cols, cell_size=cell_size)
    return SquareGrid(rows, cols, connectivity=int(kind[-1]), cell_size=cell_size)


def random_walk(grid: Grid, rng: np.random.Generator, max_len: int) -> np.ndarray:
    """A self-avoiding random walk of 2..max_len cells, built from grid.neighbors only."""
    cells = [int(rng.integers(grid.n_cells))]
    seen = set(cells)
    while len(cells) < max_len:
        options = [int(c) for c in grid.neighbors[cells[-1]] if c >= 0 and c not in seen]
        if not options:
            break
        cells.append(options[int(rng.integers(len(options)))])
        seen.add(cells[-1])
    assert len(cells) >= 2  # every cell of a >= 2-cell grid has a neighbour
    return np.array(cells, dtype=np.int64)


def inside_channel(grid: Grid, pts: np.ndarray, channel: np.ndarray) -> np.ndarray:
    """Per point: does it lie in one of the channel's cells (closed, up to rounding)?

    grid.locate decides first; a point it puts elsewhere is accepted only if it lies on the
    boundary of a channel cell to within 1e-9 cell sizes (the corner a diagonal move passes
    through is shared by four cells, and locate gives it to one of them).
    """
    ok = np.isin(grid.locate(pts), channel)
    tol = 1e-9 * grid.cell_size
    for cell in np.unique(channel):
        if ok.all():
            break
        poly = grid.cell_polygon(int(cell))
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.hypot(normals[:, 0], normals[:, 1])[:, None]
        rest = np.flatnonzero(~ok)
        signed = np.einsum("kij,ij->ki", pts[rest, None, :] - poly[None, :, :], normals)
        ok[rest[signed.max(axis=1) <= tol]] = True
    return ok


def dist_to_segment(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((pts - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.hypot(*(pts - (a + t[:, None] * ab)).T)


def wrap(angle):
    return np.angle(np.exp(1j * np.asarray(angle)))


def point_in_cell(grid: Grid, cell: int, rng: np.random.Generator) -> np.ndarray:
    """A random point well inside ``cell``: within 0.95 of the inradius (s/2 for both kinds)."""
    rho = 0.95 * 0.5 * grid.cell_size * math.sqrt(rng.random())
    ang = rng.uniform(0, 2 * math.pi)
    return grid.centers[cell] + rho * np.array([math.cos(ang), math.sin(ang)])


grid_params = st.tuples(
    st.sampled_from(["square4", "square8", "hex"]),
    st.integers(1, 7),
    st.integers(2, 7),
    st.sampled_from([0.5, 1.0, 3.7]),
)


# ----------------------------------------------------------------------------- §6.1
def test_polygonal_path__waypoints_are_end_points_and_centres():
    g = SquareGrid(3, 4, connectivity=8, cell_size=2.0)
    cells = [g.index(0, 0), g.index(1, 1), g.index(1, 2), g.index(2, 3)]
    np.testing.assert_allclose(polygonal_path(g, cells), [[1, 1], [3, 3], [5, 3], [7, 5]])
    pts = polygonal_path(g, cells, origin_point=(0.2, 1.9), target_point=(7.5, 4.1))
    np.testing.assert_allclose(pts, [[0.2, 1.9], [3, 3], [5, 3], [7.5, 4.1]])


@pytest.mark.parametrize(
    "bad", [(0.2 + 1j, 1.9), np.array([0.2, 1.9], dtype=complex), (True, False), ("0.2", "1.9")]
)
def test_polygonal_path__end_point_that_is_not_real_metres_is_refused(bad):
    """A complex point is not cast (dropping its imaginary part); bool and text are refused."""
    g = SquareGrid(3, 4, connectivity=8, cell_size=2.0)
    cells = [g.index(0, 0), g.index(1, 1)]
    with pytest.raises(ValueError, match="origin_point=.*is not an \\(x, y\\) point"):
        polygonal_path(g, cells, origin_point=bad)


def test_polygonal_path__accepts_a_path_object():
    g = HexGrid(2, 3)
    p = Path(np.array([0, 1, 4]), cost=0.0, survival=1.0, length=2.0)
    np.testing.assert_allclose(polygonal_path(g, p), g.centers[[0, 1, 4]])
    assert refine_path(g, p, 0.2).cells.tolist() == [0, 1, 4]


# ----------------------------------------------------------------------------- geometry
def test_refine__right_angle_by_hand():
    # East from (0.5, 0.5) to the vertex (1.5, 0.5), then north to (1.5, 1.5): a left turn of 90°.
    g = SquareGrid(2, 2, connectivity=4)
    r = 0.4
    curve = refine_path(g, [0, 1, 3], r)
    line1, arc, line2 = curve.segments
    assert isinstance(line1, LineSegment) and isinstance(arc, ArcSegment)
    assert isinstance(line2, LineSegment)
    d = r * math.tan(math.pi / 4)  # Eq. 9 with theta = half the 90° deflection
    np.testing.assert_allclose(line1.start, (0.5, 0.5))
    np.testing.assert_allclose(line1.end, (1.5 - d, 0.5))
    np.testing.assert_allclose(arc.center, (1.5 - r, 0.5 + r))
    assert arc.radius == r and arc.direction == 1 and arc.vertex == 1
    np.testing.assert_allclose([arc.start_angle, arc.end_angle], [-math.pi / 2, 0.0], atol=1e-12)
    np.testing.assert_allclose(arc.start, line1.end, atol=1e-12)
    np.testing.assert_allclose(arc.end, (1.5, 0.5 + d), atol=1e-12)
    np.testing.assert_allclose(line2.start, arc.end, atol=1e-12)
    np.testing.assert_allclose(line2.end, (1.5, 1.5))
    assert curve.length == pytest.approx(2.0 - 2 * d + r * math.pi / 2, rel=1e-12)
    assert curve.polygon_length == pytest.approx(2.0)
    assert curve.feasible and curve.violations == ()
    # Midpoint of the arc: on the circle, at 45° between the two tangent points.
    mid, hdg = curve.evaluate([line1.length + arc.length / 2])
    np.testing.assert_allclose(mid[0], (1.5 - r + r * SQ2 / 2, 0.5 + r - r * SQ2 / 2), atol=1e-12)
    assert hdg[0] == pytest.approx(math.pi / 4)


def test_refine__right_turn_goes_clockwise():
    g = SquareGrid(2, 2, connectivity=4)
    arc = refine_path(g, [2, 3, 1], 0.3).arcs[0]  # east along the top row, then south
    assert arc.direction == -1
    assert arc.end_angle - arc.start_angle == pytest.approx(-math.pi / 2)
    np.testing.assert_allclose(arc.center, (1.5 - 0.3, 1.5 - 0.3))


def test_refine__collinear_vertices_need_no_arc():
    g = SquareGrid(1, 5, connectivity=4, cell_size=2.0)
    curve = refine_path(g, [0, 1, 2, 3, 4], r_min=100.0)  # any radius: nothing to smooth
    assert curve.feasible
    assert len(curve.segments) == 1 and isinstance(curve.segments[0], LineSegment)
    assert curve.length == pytest.approx(8.0)


def test_refine__two_cells_give_one_straight_piece():
    g = HexGrid(2, 2, cell_size=3.0)
    curve = refine_path(g, [0, 1], r_min=1.0, origin_point=g.centers[0] + (0.2, 0.4))
    assert len(curve.segments) == 1
    assert curve.length == pytest.approx(np.hypot(*(g.centers[1] - g.centers[0] - (0.2, 0.4))))


@settings(max_examples=examples(60), deadline=None)
@given(params=grid_params, seed=st.integers(0, 2**32 - 1), frac=st.floats(0.05, 1.0))
def test_refine__tangent_continuous_radius_r_min_and_length_formula(params, seed, frac):
    grid = make_grid(*params)
    rng = np.random.default_rng(seed)
    cells = random_walk(grid, rng, 20)
    r = frac * max_r_min(grid)
    curve = refine_path(grid, cells, r)
    assert curve.feasible
    segs = curve.segments
    for a, b in zip(segs[:-1], segs[1:], strict=True):
        np.testing.assert_allclose(a.end, b.start, atol=1e-9 * grid.cell_size)  # position
        _, ha = a.evaluate(np.array([a.length]))
        _, hb = b.evaluate(np.array([0.0]))
        assert abs(wrap(ha[0] - hb[0])) < 1e-9  # heading: the arcs are tangential
    for arc in curve.arcs:
        assert arc.radius == r
        for p in (arc.start, arc.end):
            assert math.hypot(p[0] - arc.center[0], p[1] - arc.center[1]) == pytest.approx(r)
    # Length by hand: polygon length, minus 2 d per turning vertex, plus r * phi per arc.
    pts = polygonal_path(grid, cells)
    v = np.diff(pts, axis=0)
    hd = np.arctan2(v[:, 1], v[:, 0])
    phi = np.abs(wrap(np.diff(hd)))
    expected = np.hypot(*v.T).sum() - np.sum(2 * r * np.tan(phi / 2)) + np.sum(r * phi)
    assert curve.length == pytest.approx(expected, rel=1e-9)
    assert len(curve.arcs) == int(np.sum(phi > 1e-9))
    # The curve starts and ends at the polygon's end points.
    ends = curve.sample(n=2)
    np.testing.assert_allclose(ends, pts[[0, -1]], atol=1e-9 * grid.cell_size)


# ----------------------------------------------------------------------------- the channel
@settings(max_examples=examples(120), deadline=None)
@given(params=grid_params, seed=st.integers(0, 2**32 - 1), frac=st.floats(0.05, 1.0))
@example(params=("square8", 6, 7, 1.0), seed=1, frac=1.0)
@example(params=("hex", 7, 4, 1.0), seed=2, frac=1.0)
@example(params=("square4", 5, 2, 3.7), seed=3, frac=1.0)
def test_refine__curve_stays_in_channel_when_condition_holds(params, seed, frac):
    grid = make_grid(*params)
    rng = np.random.default_rng(seed)
    cells = random_walk(grid, rng, 30)
    r = frac * max_r_min(grid)
    check_r_min(grid, r)  # the condition holds ...
    curve = refine_path(grid, cells, r)
    assert curve.feasible  # ... so every vertex is smoothed
    pts = curve.sample(grid.cell_size / 40)
    assert inside_channel(grid, pts, cells).all()


@settings(max_examples=examples(80), deadline=None)
@given(params=grid_params, seed=st.integers(0, 2**32 - 1), r_rel=st.floats(0.05, 1.5))
def test_refine__flags_exactly_the_turns_that_do_not_fit(params, seed, r_rel):
    grid = make_grid(*params)
    rng = np.random.default_rng(seed)
    cells = random_walk(grid, rng, 25)
    r = r_rel * grid.cell_size
    curve = refine_path(grid, cells, r, on_violation="flag")
    table = allowed_turns(grid, r)
    dirs = [
        grid.direction_between(int(a), int(b)) for a, b in zip(cells[:-1], cells[1:], strict=True)
    ]
    expected = [i + 1 for i in range(len(dirs) - 1) if not table[dirs[i], dirs[i + 1]]]
    assert [v.vertex for v in curve.violations] == expected
    assert curve.feasible == (not expected)
    for v in curve.violations:
        assert v.cell == cells[v.vertex]
        assert v.tangent_length > v.budget and v.max_r_min < r
    # Flagged corners stay sharp: the curve still never leaves the channel.
    assert inside_channel(grid, curve.sample(grid.cell_size / 40), cells).all()
    if expected:
        with pytest.raises(RefinementError) as err:
            refine_path(grid, cells, r)
        assert [v.vertex for v in err.value.violations] == expected
    else:
        assert refine_path(grid, cells, r).length == pytest.approx(curve.length)


@settings(max_examples=examples(60), deadline=None)
@given(params=grid_params, seed=st.integers(0, 2**32 - 1), frac=st.floats(0.05, 1.0))
def test_refine__custom_end_points_leave_channel_only_on_first_and_last_leg(params, seed, frac):
    grid = make_grid(*params)
    rng = np.random.default_rng(seed)
    cells = random_walk(grid, rng, 15)
    o, t = point_in_cell(grid, cells[0], rng), point_in_cell(grid, cells[-1], rng)
    curve = refine_path(grid, cells, frac * max_r_min(grid), o, t, on_violation="flag")
    pts = curve.sample(grid.cell_size / 40)
    np.testing.assert_allclose(pts[[0, -1]], [o, t], atol=1e-9)
    out = ~inside_channel(grid, pts, cells)
    w = curve.waypoints
    tol = 1e-9 * grid.cell_size
    on_leg = (dist_to_segment(pts, w[0], w[1]) < tol) | (dist_to_segment(pts, w[-2], w[-1]) < tol)
    assert on_leg[out].all()
    # Interior vertices (centre to centre) only ever fail where the grid's table says so.
    table = allowed_turns(grid, curve.r_min)
    for v in curve.violations:
        if 2 <= v.vertex <= len(cells) - 3:
            k_in = grid.direction_between(int(cells[v.vertex - 1]), int(cells[v.vertex]))
            k_out = grid.direction_between(int(cells[v.vertex]), int(cells[v.vertex + 1]))
            assert not table[k_in, k_out]


def test_refine__arc_would_leave_the_cell_just_beyond_the_limit():
    # The condition is tight: at the largest r_min the arc touches its cell's edge midpoints.
    g = HexGrid(3, 3)
    cells = [g.index(1, 0), g.index(1, 1), g.index(2, 1)]  # east, then 120° to north-west
    assert g.direction_between(cells[1], cells[2]) == 2
    r = max_r_min(g)
    curve = refine_path(g, cells, r)
    arc = curve.arcs[0]
    mids = [(g.centers[a] + g.centers[b]) / 2 for a, b in zip(cells[:-1], cells[1:], strict=True)]
    np.testing.assert_allclose([arc.start, arc.end], mids, atol=1e-12)
    with pytest.raises(RefinementError):
        refine_path(g, cells, r * 1.001)
    # The channel test itself tells inside from outside.
    probe = np.array(
        [g.centers[cells[1]], g.centers[g.index(0, 1)], g.centers[cells[0]] - (0.6, 0)]
    )
    assert inside_channel(g, probe, np.array(cells)).tolist() == [True, False, False]


# ----------------------------------------------------------------------------- violations
def test_refine__error_names_vertex_cell_turn_r_min_and_largest_r_min():
    g = HexGrid(3, 3, cell_size=2.0)
    cells = [g.index(1, 0), g.index(1, 1), g.index(2, 1)]  # a 120° turn at cell (1, 1)
    with pytest.raises(RefinementError) as err:
        refine_path(g, cells, r_min=1.0)
    msg = str(err.value)
    largest = 1.0 / math.tan(math.pi / 3)  # (s / 2) / tan(60°), s = 2 m
    assert "vertex 1" in msg and f"cell {g.index(1, 1)}" in msg and "120.0°" in msg
    assert "r_min=1 m" in msg and f"{largest:.6g}" in msg
    assert isinstance(err.value, ValueError)
    (v,) = err.value.violations
    assert v.max_r_min == pytest.approx(largest) and v.turn == pytest.approx(2 * math.pi / 3)
    flagged = refine_path(g, cells, 1.0, on_violation="flag")
    assert not flagged.feasible and flagged.violations == (v,)
    assert flagged.arcs == () and flagged.length == pytest.approx(flagged.polygon_length)
    assert refine_path(g, cells, largest).feasible


# ----------------------------------------------------------------------------- Eq. 10 helpers
def test_max_turn_for_r_min__turns_it_allows_always_refine():
    rng = np.random.default_rng(7)
    checked = 0
    for g in (SquareGrid(6, 5, 8), HexGrid(5, 6)):
        d = g.max_degree
        for r in (0.2, 0.3, 0.6, 1.0):
            k = max_turn_for_r_min(g, r)
            for _ in range(40):
                cells = random_walk(g, rng, 8)
                dirs = np.array(
                    [g.direction_between(a, b) for a, b in zip(cells[:-1], cells[1:], strict=True)]
                )
                steps = np.minimum(np.diff(dirs) % d, -np.diff(dirs) % d)  # [direction steps]
                if np.all(steps <= k):
                    assert refine_path(g, cells, r).feasible
                    checked += 1
                else:
                    assert not refine_path(g, cells, r, on_violation="flag").feasible or d == 8
    assert checked > 20


def test_check_r_min__returns_or_raises():
    g = SquareGrid(3, 3, 8, cell_size=2.0)
    assert check_r_min(g, 0.4) == 0.4
    assert check_r_min(g, 1.0, max_turn=2) == 1.0
    with pytest.raises(RefinementError, match=r"r_min <= 0\.414214.*limit turns to 2 steps"):
        check_r_min(g, 1.0)


# ----------------------------------------------------------------------------- sampling
def test_sample__spacing_and_count():
    g = SquareGrid(4, 4, 8)
    curve = refine_path(g, [0, 5, 6, 11, 15], 0.15)
    pts = curve.sample(0.05)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    assert gaps.max() <= 0.05 + 1e-12
    assert len(pts) == math.ceil(curve.length / 0.05) + 1
    assert gaps.sum() == pytest.approx(curve.length, rel=1e-3)  # chords of a fine sampling
    assert curve.sample(n=7).shape == (7, 2)
    np.testing.assert_allclose(curve.sample(n=2), g.centers[[0, 15]])


def test_refined_path__is_frozen_with_read_only_arrays():
    curve = refine_path(SquareGrid(2, 2, 4), [0, 1, 3], 0.2)
    assert isinstance(curve, RefinedPath)
    with pytest.raises(AttributeError):
        curve.length = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        curve.waypoints[0, 0] = 9.0


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "big", None, True])
def test_refine__bad_r_min(bad):
    g = SquareGrid(2, 2, 4)
    with pytest.raises(ValueError, match="r_min="):
        refine_path(g, [0, 1, 3], bad)
    for fn in (check_r_min, max_turn_for_r_min, allowed_turns):
        with pytest.raises(ValueError, match="r_min="):
            fn(g, bad)


@pytest.mark.parametrize(
    ("cells", "match"),
    [
        ([0], "at least 2"),
        ([], "at least 2"),
        ([[0, 1], [2, 3]], "at least 2"),
        ([0, 2], "not adjacent"),
        ([0, 5, 1], "not adjacent"),
        ([0, 1, 0], "repeats"),
        ([0, 1, 2, 1], "repeats"),
        ([0.0, 1.0], "integer"),
        ([0, 1, 99], r"cells\[2\]=99 is outside"),
        ([-1, 0], r"cells\[0\]=-1 is outside"),
    ],
)
def test_refine__bad_cells(cells, match):
    g = SquareGrid(3, 3, 4)
    with pytest.raises(ValueError, match=match):
        refine_path(g, cells, 0.3)
    with pytest.raises(ValueError, match=match):
        polygonal_path(g, cells)


def test_refine__bad_points_grid_and_options():
    g = SquareGrid(3, 3, 4)
    with pytest.raises(ValueError, match="origin_point=.*not inside its cell 0"):
        refine_path(g, [0, 1], 0.3, origin_point=(1.5, 0.5))
    with pytest.raises(ValueError, match="target_point=.*finite"):
        refine_path(g, [0, 1], 0.3, target_point=(np.nan, 0.5))
    with pytest.raises(ValueError, match="origin_point=.*finite"):
        polygonal_path(g, [0, 1], origin_point=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="on_violation='ignore'"):
        refine_path(g, [0, 1], 0.3, on_violation="ignore")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="grid=.*not a Grid"):
        refine_path("grid", [0, 1], 0.3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_turn=4 is outside 1..3"):
        max_r_min(SquareGrid(2, 2, 8), max_turn=4)
    with pytest.raises(ValueError, match="max_turn=0 is outside"):
        check_r_min(SquareGrid(2, 2, 8), 0.1, max_turn=0)


def test_sample__bad_arguments():
    curve = refine_path(SquareGrid(2, 2, 4), [0, 1, 3], 0.2)
    with pytest.raises(ValueError, match="exactly one"):
        curve.sample()
    with pytest.raises(ValueError, match="exactly one"):
        curve.sample(0.1, n=5)
    with pytest.raises(ValueError, match="n=1"):
        curve.sample(n=1)
    with pytest.raises(ValueError, match="spacing=0"):
        curve.sample(0.0)
    with pytest.raises(ValueError, match="NaN"):
        curve.evaluate([np.nan])


@pytest.mark.parametrize(
    ("s", "shown"),
    [("0.5", "<U3"), ([True], "bool"), ([0.5 + 1j], "complex128"), ([None], "object")],
)
def test_refine__evaluate_takes_real_arc_lengths_only(s, shown):
    # "0.5" was parsed, True taken for 1.0 m and a complex length lost its imaginary part
    curve = refine_path(SquareGrid(2, 2, 4), [0, 1, 3], 0.2)
    with pytest.raises(ValueError, match=rf"^s has dtype {shown}: give arc lengths in metres"):
        curve.evaluate(s)
    pts, _ = curve.evaluate([0, 1])  # integers are lengths too
    assert pts.shape == (2, 2)
