"""Synthetic maps: ``random-areas`` (:func:`random_areas`, §8-style maps on any grid) and
``tiny`` (:func:`tiny`, a hand-written 5x7 map for tests and examples)."""

from __future__ import annotations

import math

import numpy as np

from ..grid import SquareGrid
from ..risk import RiskMap
from ..scenario import Scenario, ScenarioError
from ..validation import check_choice, check_int, check_real
from .areas import ThreatArea, paint_areas
from .common import check_model, make_grid, scenario_rng

__all__ = ["random_areas", "tiny"]


def random_areas(
    rows: int = 30,
    cols: int = 30,
    k: int = 5,
    *,
    seed: int = 0,
    grid: str = "square8",
    model: str = "latent",
    p_max: float = 0.9,
    origin: tuple[int, int] | None = None,
    target: tuple[int, int] | None = None,
    n_uavs: int = 1,
    walls: bool = False,
    cell_size: float = 1.0,
    texture: str = "cell",
) -> Scenario:
    """A seeded map of ``k`` random elliptic threat areas in the manner of §8, on any grid.

    Each area has a uniform random centre in the region, semi-axes between 5% and 20% of the
    region's smaller side and a random orientation; its cells get P(S_i) uniform in
    ``[0, p_max)``, so with ``p_max <= 1`` no cell has P(S) = 1 and every target is
    reachable. ``walls=True`` instead sets P(S) = 1 in the areas (impassable obstacles); then a
    path may not exist.

    Parameters
    ----------
    rows, cols : int
        Grid shape [cells].
    k : int
        Number of threat areas (>= 0).
    seed : int or numpy.random.Generator
        This and the options below are keyword-only.
    grid : {"square8", "square4", "hex"}
    model : {"latent", "independent"}
    p_max : float
        Upper end of the uniform P(S_i), in (0, 1].
    origin, target : (row, col), optional
        Default: the last cell ``(rows-1, cols-1)`` and the first cell ``(0, 0)``. Both are
        given zero risk.
    n_uavs : int
    walls : bool
    cell_size : float
        [m]
    texture : {"cell", "area"}
        ``"cell"``: every cell of an area draws its own uniform P(S_i) (a rough map, whose
        least-cost routes zigzag between cells); ``"area"``: one uniform draw per area,
        shared by its cells (smooth areas of constant risk).
    """
    g = make_grid(grid, rows, cols, cell_size)
    k_max = max(g.n_cells, 1000)  # areas may overlap; the bound keeps the painting finite
    k = check_int(
        "k",
        k,
        lo=0,
        hi=k_max,
        hint=f"give the number of threat areas, in [0, max(n_cells, 1000) = {k_max}]",
        error=ScenarioError,
    )
    p_max = check_real("p_max", p_max, hint="give a probability in (0, 1]", error=ScenarioError)
    if not 0.0 < p_max <= 1.0:
        raise ScenarioError(
            f"p_max={p_max!r} must lie in (0, 1]; use walls=True for impassable areas."
        )
    check_choice("texture", texture, ("cell", "area"), error=ScenarioError)
    walls = check_choice("walls", walls, (False, True), error=ScenarioError)
    rng = scenario_rng(seed)
    xmin, xmax, ymin, ymax = g.extent
    side = min(xmax - xmin, ymax - ymin)
    areas = []
    for _ in range(int(k)):
        cx, cy = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        a, b = rng.uniform(0.05 * side, 0.2 * side, size=2)
        angle = rng.uniform(0.0, math.pi)
        lo, hi = (1.0, 1.0) if walls else (0.0, p_max)
        if texture == "area" and not walls:
            lo = hi = float(min(rng.uniform(0.0, p_max), np.nextafter(1.0, 0.0)))
        areas.append(
            ThreatArea(
                (cx, cy), (max(a, 0.5 * g.cell_size), max(b, 0.5 * g.cell_size)), angle, lo, hi
            )
        )
    p = paint_areas(g, areas, rng)
    o = g.cell_of("origin", (g.rows - 1, g.cols - 1) if origin is None else origin)
    t = g.cell_of("target", (0, 0) if target is None else target)
    p[[o, t]] = 0.0
    risk = RiskMap.from_kill_probability(g, p, check_model(model))
    return Scenario(
        g,
        risk,
        g.row_col(o),
        g.row_col(t),
        n_uavs=n_uavs,
        time_limit=g.n_cells,
        name="random-areas",
    )


# ------------------------------------------------------------------------------- tiny
def tiny(model: str = "latent", n_uavs: int = 1) -> Scenario:
    """A 5x7 square-8 map with a risky direct route and a longer zero-risk detour.

    ::

        row 0   O . H H H . T        O origin (0, 0), T target (0, 6)
        row 1   . . H X H . .        H: P(S) = 0.6, X: P(S) = 0.9
        row 2   . . H X H . .
        row 3   . . H H H . .
        row 4   . . . . . . .        the safe detour runs along row 4

    The direct route (6 moves) crosses three threat cells; the detour (10 moves) has zero
    risk, so both Eq. 6 and Eq. 7 with c < 0.5 choose the detour.
    """
    grid = SquareGrid(5, 7, connectivity=8)
    p = np.zeros((5, 7))
    p[0:4, 2:5] = 0.6
    p[1:3, 3] = 0.9
    risk = RiskMap.from_kill_probability(grid, p, check_model(model))
    return Scenario(grid, risk, (0, 0), (0, 6), n_uavs=n_uavs, time_limit=grid.n_cells, name="tiny")
