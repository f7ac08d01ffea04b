"""Polygonal path through a channel of cells and its smoothing by arcs of radius ``r_min``.

Paper §6.1 (the polygonal path) and §6.2 (path refinement, Eq. 9 and Eq. 10).

Geometry of one vertex (Eq. 9)
------------------------------
At a vertex ``V`` the path comes in along the unit vector ``u_in`` and leaves along
``u_out``. Let ``phi`` in ``[0, pi)`` be the *deflection* (the change of heading, "turn
angle") and ``alpha = pi - phi`` the angle between the two segments at ``V``. The circle of
radius ``r`` tangent to both segments touches them at distance

    d = r * tan(phi / 2) = r * cot(alpha / 2)

from ``V`` (Figure 6.4). So the ``theta`` of Eq. 9, ``d = r_min * tan(theta)``, is **half the
deflection**, ``theta = phi / 2 = (pi - alpha) / 2``. The paper's "minimum angle between
vertices 2 pi / 3 gives minimum theta pi / 6" is the gentlest hexagonal turn (60°). But ``d``
grows with ``theta``, so the turn that limits ``r_min`` is the *sharpest* one the path makes,
not the gentlest: on a hex grid a path may also turn by 120° (``theta = pi / 3``), on a
square-8 grid by 45°, 90° or 135° (``theta`` = pi/8, pi/4, 3 pi/8), on a square-4 grid only
by 90° (``theta = pi / 4``, the paper's value for squares). A 180° turn would revisit a cell.

The condition this module enforces (Eq. 10, re-derived)
--------------------------------------------------------
Waypoints are ``P_1`` (origin point, in cell ``a_1``), the centres ``P_i = c(a_i)`` for
``2 <= i <= l - 1``, and ``P_l`` (target point, in cell ``a_l``). Each interior vertex ``P_i``
gets the arc tangent to its two segments, with tangent length ``d_i = r_min tan(phi_i / 2)``.
The code requires, at every interior vertex ``i``,

    d_i <= b_in(i)  and  d_i <= b_out(i),

where the *budget* ``b`` of a segment at ``P_i`` is the length of the part of that segment
that lies in the cell ``a_i``:

* for a segment between two centres this is **half its length**: ``s / 2`` for an edge move
  (hex and square) and ``sqrt(2) s / 2`` for a diagonal move of a square-8 grid (``s`` is
  ``grid.cell_size``), because a segment between adjacent centres leaves one cell and enters
  the next at its midpoint (the shared edge's midpoint, or the shared corner). Both ends of
  such a segment may carry an arc, so neither may take more than half of it;
* for the first segment ``P_1 P_2`` (no arc at ``P_1``) it is the part of that segment inside
  ``a_2`` (never less than the cell's inradius ``s / 2``; exactly half the segment when
  ``P_1`` is the centre of ``a_1``), and likewise for the last segment.

Why this guarantees the channel: the arc at ``P_i`` lies in the triangle formed by ``P_i`` and
its two tangent points (it is bounded by the two tangent lines and the chord). With the budget
above, both tangent points lie in cell ``a_i``, and so does ``P_i``; cells are convex, so the
triangle, and the arc, lie in cell ``a_i``. The straight pieces lie on the polygon, and a
segment between adjacent centres lies in the union of their two cells. Hence, **with the
default origin and target points (cell centres) the whole refined curve lies in the channel
cells** ``a_1 ... a_l``. With other origin/target points, only the first leg before it enters
``a_2`` and the last leg after it leaves ``a_{l-1}`` may cross other cells (the paper's
"possible exceptions at the origin and target cells"). We do not let the arc at ``P_2`` run
into ``a_1``: the union of two adjacent cells is not convex (hex cells, diagonal moves through
a corner), so that arc could cross a third cell.

For a turn between grid moves ``k_in -> k_out`` this gives ``r_min <= min(b_in, b_out) /
tan(phi / 2)``. Worked out for ``cell_size = s``:

============  ===========  ==========================================  ==============
grid          turn         largest r_min                               value
============  ===========  ==========================================  ==============
square-4      90°          (s / 2) / tan(45°) = s / 2                  0.500 s
square-8      45°          (s / 2) / tan(22.5°) = (1 + sqrt 2) s / 2    1.207 s
square-8      90° edges    (s / 2) / tan(45°) = s / 2                  0.500 s
square-8      90° diags    (sqrt 2 s / 2) / tan(45°) = s / sqrt 2      0.707 s
square-8      135°         (s / 2) / tan(67.5°) = (sqrt 2 - 1) s / 2    0.207 s
hex           60°          (s / 2) / tan(30°) = sqrt(3) s / 2          0.866 s
hex           120°         (s / 2) / tan(60°) = s / (2 sqrt 3)         0.289 s
============  ===========  ==========================================  ==============

(The paper's Eq. 10 for hexagons, ``s >= r_min tan(pi / 6)``, lets one arc take the whole
segment; with arcs at both ends of a segment it must be ``s / 2 >= r_min tan(pi / 6)``, and
it only covers 60° turns.) :func:`max_r_min` gives the largest ``r_min`` for which every turn
the grid allows (or every turn up to ``max_turn`` direction steps) can be smoothed;
:func:`max_turn_for_r_min` is its inverse, for turn-limited planning; both live in
:mod:`planners.turns` (re-exported here).

The curve it builds, :class:`RefinedPath` of :class:`LineSegment` and :class:`ArcSegment`
pieces, is a value of :mod:`planners.curve`; the turn tables the derivation implies live in
:mod:`planners.turns`.

Examples
--------
>>> from uavthreat_env.grid import SquareGrid
>>> g = SquareGrid(3, 3, connectivity=4)
>>> cells = [g.index(0, 0), g.index(0, 1), g.index(1, 1)]   # east, then north: a 90° turn
>>> curve = refine_path(g, cells, r_min=0.5)
>>> [type(s).__name__ for s in curve.segments]
['LineSegment', 'ArcSegment', 'LineSegment']
>>> round(curve.length, 6) == round(2 - 2 * 0.5 + 0.5 * np.pi / 2, 6)
True
>>> round(max_r_min(g), 6), max_turn_for_r_min(g, 0.6)
(0.5, 0)
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.validation import check_choice

from .curve import ArcSegment, LineSegment, RefinedPath, RefinementError, Segment, Violation
from .turns import (
    COLLINEAR,
    SLACK,
    allowed_turns,
    check_grid,
    check_length,
    check_max_turn,
    max_r_min,
    max_turn_for_r_min,
)

__all__ = [
    "RefinementError",
    "LineSegment",
    "ArcSegment",
    "Violation",
    "RefinedPath",
    "polygonal_path",
    "refine_path",
    "max_r_min",
    "check_r_min",
    "max_turn_for_r_min",
    "allowed_turns",
]


# --------------------------------------------------------------------------- validation
def _check_cells(grid: Grid, path_or_cells: object) -> NDArray[np.int64]:
    """The channel as int64 flat ids: >= 2 distinct cells on the grid, consecutive ones adjacent."""
    raw = getattr(path_or_cells, "cells", path_or_cells)
    try:
        arr = np.asarray(raw)
    except (TypeError, ValueError):  # ragged nesting
        raise ValueError(f"cells={raw!r} is not a flat sequence of cell ids (or a Path).") from None
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(
            f"cells={arr.tolist()!r} is not a sequence of at least 2 flat cell ids: "
            "a path runs from the origin cell to a different target cell."
        )
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"cells has dtype {arr.dtype}: give integer flat cell ids (or a Path).")
    idx = arr.astype(np.int64)
    bad = np.flatnonzero((idx < 0) | (idx >= grid.n_cells))
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"cells[{k}]={int(idx[k])} is outside the grid: flat ids run from 0 to {grid.n_cells - 1}."
        )
    adjacent = (grid.neighbors[idx[:-1]] == idx[1:, None]).any(axis=1)
    if not adjacent.all():
        k = int(np.flatnonzero(~adjacent)[0])
        raise ValueError(
            f"cells {int(idx[k])} and {int(idx[k + 1])} (positions {k}, {k + 1}) are not adjacent: "
            "consecutive cells of a path must be neighbours."
        )
    _, first = np.unique(idx, return_index=True)
    if first.size != idx.size:
        dup = np.setdiff1d(np.arange(idx.size), first)[0]
        raise ValueError(
            f"cells[{int(dup)}]={int(idx[dup])} repeats an earlier cell: a path (§4) visits each "
            "cell once, and a return would need a turn that no arc can smooth."
        )
    return idx


def _check_point(grid: Grid, name: str, point: object, cell: int) -> NDArray[np.float64]:
    try:
        raw = np.asarray(point)
        if raw.dtype.kind not in "iuf":  # complex, bool, text, objects: never a silent cast
            raise TypeError
        p = raw.astype(np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={point!r} is not an (x, y) point in metres.") from None
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name}={point!r} is not a finite (x, y) point in metres.")
    if int(grid.locate(p)[0]) != cell:
        raise ValueError(
            f"{name}=({p[0]:g}, {p[1]:g}) is not inside its cell {cell}: give a point in that "
            "cell, or None for the cell's centre."
        )
    return p


# --------------------------------------------------------------------------- §6.1
def polygonal_path(
    grid: Grid,
    cells: object,
    origin_point: ArrayLike | None = None,
    target_point: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """The §6.1 polygonal path through the channel ``(a_1, ..., a_l)``.

    Waypoints: the origin point (in ``a_1``) -> the centres of ``a_2 ... a_{l-1}`` -> the
    target point (in ``a_l``).

    Parameters
    ----------
    grid : Grid
    cells : Path or sequence of int
        The channel, origin cell first; consecutive cells must be adjacent, none repeated.
    origin_point, target_point : (x, y), optional
        Start and end [m]; they must lie in the origin and target cells. Default: the centres.

    Returns
    -------
    ndarray, shape (l, 2)
        The waypoints [m].

    Examples
    --------
    >>> from uavthreat_env.grid import SquareGrid
    >>> polygonal_path(SquareGrid(3, 3), [0, 4, 5]).tolist()
    [[0.5, 0.5], [1.5, 1.5], [2.5, 1.5]]
    """
    grid = check_grid(grid)
    idx = _check_cells(grid, cells)
    pts = grid.centers[idx].astype(np.float64)  # copy: fancy indexing
    if origin_point is not None:
        pts[0] = _check_point(grid, "origin_point", origin_point, int(idx[0]))
    if target_point is not None:
        pts[-1] = _check_point(grid, "target_point", target_point, int(idx[-1]))
    return pts


# --------------------------------------------------------------------------- §6.2
def _exit_distance(polygon: NDArray[np.float64], origin: NDArray[np.float64], u: NDArray) -> float:
    """Distance [m] from ``origin`` (inside the convex CCW ``polygon``) along ``u`` to its boundary."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # outward for counter-clockwise order
    toward = normals @ u
    gap = np.einsum("ij,ij->i", normals, polygon - origin)  # >= 0 for an inside origin
    out = toward > 1e-15 * np.hypot(normals[:, 0], normals[:, 1])  # relative: any cell size
    return float(np.min(gap[out] / toward[out]))


def _budgets(
    grid: Grid, idx: NDArray[np.int64], pts: NDArray[np.float64]
) -> tuple[NDArray, NDArray]:
    """Per interior vertex: the most its incoming / outgoing segment gives to its arc [m]."""
    seg = np.hypot(*np.diff(pts, axis=0).T)  # (l-1,) [m]
    b_in = seg[:-1] / 2.0  # vertex i = 1..l-2 (0-based) takes segment i-1 ...
    b_out = seg[1:] / 2.0  # ... and segment i
    if len(idx) >= 3:
        # The first and last legs carry no arc at their outer end: they give the vertex the
        # whole part of the leg inside its cell (half the leg when the end point is a centre).
        c1 = pts[1]
        b_in[0] = min(
            seg[0], _exit_distance(grid.cell_polygon(int(idx[1])), c1, _unit(pts[0] - c1))
        )
        cl = pts[-2]
        b_out[-1] = min(
            seg[-1], _exit_distance(grid.cell_polygon(int(idx[-2])), cl, _unit(pts[-1] - cl))
        )
    return b_in, b_out


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / math.hypot(v[0], v[1])


def refine_path(
    grid: Grid,
    path_or_cells: object,
    r_min: float,
    origin_point: ArrayLike | None = None,
    target_point: ArrayLike | None = None,
    on_violation: Literal["raise", "flag"] = "raise",
) -> RefinedPath:
    """Smooth every vertex of the §6.1 polygon by the tangential arc of radius ``r_min`` (§6.2).

    At each interior vertex with deflection ``phi`` the corner is replaced by the arc of
    radius ``r_min`` tangent to both segments, whose tangent points are
    ``d = r_min tan(phi / 2)`` from the vertex (Eq. 9 with ``theta = phi / 2``). Collinear
    vertices get no arc. The arc must fit in the vertex's own cell: ``d`` may not exceed the
    budgets of the module docstring (half of each adjacent centre-to-centre segment; the part
    inside the cell for the first and last legs). Under that condition the curve stays in the
    channel cells (all of it with the default end points, otherwise all but the legs from the
    origin point into ``a_2`` and from ``a_{l-1}`` to the target point).

    Parameters
    ----------
    grid : Grid
    path_or_cells : Path or sequence of int
        The channel ``a_1 ... a_l`` (``l >= 2``, adjacent, no repeats).
    r_min : float
        Minimum turn radius of the UAV [m], > 0.
    origin_point, target_point : (x, y), optional
        Start and end of the curve [m], inside the origin / target cell; default the centres.
    on_violation : {"raise", "flag"}
        If some vertex cannot be smoothed inside its cell: ``"raise"`` a
        :class:`RefinementError` naming each such vertex, its cell and turn, ``r_min`` and the
        largest ``r_min`` that works; ``"flag"`` return with ``feasible=False``, the vertices
        in ``violations`` left as sharp corners (so the curve never leaves the channel).

    Returns
    -------
    RefinedPath

    Examples
    --------
    >>> from uavthreat_env.grid import HexGrid
    >>> g = HexGrid(3, 4)
    >>> curve = refine_path(g, [g.index(0, 0), g.index(0, 1), g.index(1, 1)], r_min=0.8)
    >>> curve.feasible, len(curve.arcs), round(curve.arcs[0].sweep, 6) == round(np.pi / 3, 6)
    (True, 1, True)
    """
    grid = check_grid(grid)
    r = check_length("r_min", r_min)
    check_choice("on_violation", on_violation, ("raise", "flag"))
    idx = _check_cells(grid, path_or_cells)
    pts = polygonal_path(grid, idx, origin_point, target_point)
    n = len(pts)

    b_in, b_out = _budgets(grid, idx, pts)
    # Per interior vertex i (1..n-2, 0-based): tangent points, or None for a corner / straight.
    corners: list[tuple[NDArray, NDArray, ArcSegment] | None] = [None] * n
    violations: list[Violation] = []
    for i in range(1, n - 1):
        u_in, u_out = _unit(pts[i] - pts[i - 1]), _unit(pts[i + 1] - pts[i])
        cross = u_in[0] * u_out[1] - u_in[1] * u_out[0]
        phi_signed = math.atan2(cross, float(u_in @ u_out))
        phi = abs(phi_signed)
        if phi < COLLINEAR:
            continue
        half_tan = math.tan(phi / 2.0)
        d = r * half_tan  # Eq. 9 [m]
        budget = min(b_in[i - 1], b_out[i - 1])  # [m]
        if d > budget * (1.0 + SLACK):
            violations.append(Violation(i, int(idx[i]), phi, d, budget, budget / half_tan))
            continue
        direction = 1 if phi_signed > 0 else -1
        t1, t2 = pts[i] - d * u_in, pts[i] + d * u_out
        left = np.array([-u_in[1], u_in[0]])
        centre = t1 + direction * r * left
        a0 = math.atan2(t1[1] - centre[1], t1[0] - centre[0])
        arc = ArcSegment(
            (float(centre[0]), float(centre[1])), r, a0, a0 + direction * phi, direction, i
        )
        corners[i] = (t1, t2, arc)

    if violations and on_violation == "raise":
        worst = min(v.max_r_min for v in violations)
        lines = "; ".join(v.describe(r) for v in violations[:5])
        more = f" (and {len(violations) - 5} more)" if len(violations) > 5 else ""
        raise RefinementError(
            f"r_min={r:g} m is too large for this path: {lines}{more}. Use r_min <= {worst:.6g} m, "
            "plan with a turn limit (max_turn_for_r_min), or pass on_violation='flag'.",
            tuple(violations),
        )

    sharp = {v.vertex for v in violations}
    segments: list[Segment] = []
    cursor = pts[0]
    tiny = 1e-12 * grid.cell_size  # [m] drop zero-length straight pieces between touching arcs
    for i in range(1, n):
        corner = corners[i] if i < n - 1 else None
        if corner is None and 0 < i < n - 1:
            if i not in sharp:
                continue  # collinear: the straight piece runs on through this vertex
            segments.append(LineSegment(_xy(cursor), _xy(pts[i])))
            cursor = pts[i]
            continue
        if corner is None:  # the end point
            if math.hypot(*(pts[i] - cursor)) > tiny:
                segments.append(LineSegment(_xy(cursor), _xy(pts[i])))
            continue
        t1, t2, arc = corner
        if math.hypot(*(t1 - cursor)) > tiny:
            segments.append(LineSegment(_xy(cursor), _xy(t1)))
        segments.append(arc)
        cursor = t2

    length = float(sum(s.length for s in segments))
    return RefinedPath(tuple(segments), pts, idx, r, length, not violations, tuple(violations))


def _xy(p: NDArray[np.float64]) -> tuple[float, float]:
    return (float(p[0]), float(p[1]))


# --------------------------------------------------------------------------- r_min check
def check_r_min(grid: Grid, r_min: float, max_turn: int | None = None) -> float:
    """Validate ``r_min`` against :func:`planners.turns.max_r_min`; return it as ``float``.

    Raises :class:`RefinementError` when some turn of up to ``max_turn`` steps (default: every
    turn the grid allows) could not be smoothed inside its cell, and ``ValueError`` when
    ``r_min`` is not a finite length > 0.
    """
    grid = check_grid(grid)
    r = check_length("r_min", r_min)
    k_max = check_max_turn(grid, max_turn)
    top = max_r_min(grid, k_max)
    if r > top * (1.0 + SLACK):
        allowed = max_turn_for_r_min(grid, r)
        raise RefinementError(
            f"r_min={r:g} m is too large for turns of up to {k_max} steps "
            f"({k_max * 360 / grid.max_degree:g}°) on this grid (cell_size={grid.cell_size:g} m): "
            f"use r_min <= {top:.6g} m, or limit turns to {allowed} steps "
            f"(max_turn_for_r_min), or use larger cells."
        )
    return r
