"""The map of §8 (Figures 6.5, 6.6 and 6.9): ``paper``, :func:`paper_section8`."""

from __future__ import annotations

import math

from ..grid import SquareGrid
from ..risk import RiskMap
from ..scenario import Scenario
from .areas import ThreatArea, paint_areas
from .common import check_model, scenario_rng

__all__ = ["paper_section8"]

# Five areas between the origin (row 29, col 29) and the target (row 2, col 4). A long
# low-risk band (area 0, a rotated rectangle) lies across the direct route with zero-risk gaps
# at both ends; area 1 sits beside the target, area 2 beside the origin, areas 3 and 4 on the
# two flanks. The safest route (c = 0, Eq. 6) goes round the end of the band (~47 moves, zero
# risk); with c = 0.1 (Eq. 7) crossing the band (2-3 cells of P(S) < 0.3, ~0.3 of weight) is
# cheaper than the ~15 extra moves (1.5) of the detour, as in Figures 6.5 and 6.6.
# Coordinates are (x, y) = (col + 0.5, row + 0.5) [m] on the unit-cell grid.
_PAPER_AREAS = (
    ThreatArea((15.5, 15.5), (15.0, 1.8), -math.pi / 4, 0.02, 0.3, shape="rectangle"),
    ThreatArea((9.0, 7.0), (3.2, 2.2), math.pi / 6, 0.2, 0.8),
    ThreatArea((24.0, 23.5), (2.5, 2.5), 0.0, 0.1, 0.6),
    ThreatArea((4.0, 17.0), (3.0, 2.0), math.pi / 3, 0.3, 0.9),
    ThreatArea((16.0, 26.0), (3.5, 2.0), -math.pi / 8, 0.3, 0.9),
)


def paper_section8(seed: int = 0, model: str = "latent", n_uavs: int = 1) -> Scenario:
    """The map of §8 (Figures 6.5, 6.6 and 6.9): 30x30 square cells with oblique moves.

    "We generated random numbers with a uniform distribution in certain areas (5 areas in
    this simulation) and assigned them to P(S_i)": five elliptic areas with uniform random
    P(S_i) (each in its own range), zero elsewhere. The origin is the paper's cell (30, 30)
    and the target its cell (3, 5), 1-based, i.e. ``(29, 29)`` and ``(2, 4)`` here; both carry
    zero risk. The areas are placed so that, as in the paper, the c = 0 path (Eq. 6) takes a
    non-direct zero-risk detour while the c = 0.1 path (Eq. 7) is shorter but crosses cells
    of non-zero P(S).

    Parameters
    ----------
    seed : int or numpy.random.Generator
        Seed of the uniform draws (the areas' shapes are fixed).
    model : {"latent", "independent"}
        Risk model of :meth:`RiskMap.from_kill_probability`.
    n_uavs : int
        Default team size (3 for Figure 6.9).
    """
    grid = SquareGrid(30, 30, connectivity=8)
    p = paint_areas(grid, _PAPER_AREAS, scenario_rng(seed))
    origin, target = (29, 29), (2, 4)
    p[[grid.index(*origin), grid.index(*target)]] = 0.0
    risk = RiskMap.from_kill_probability(grid, p, check_model(model))
    return Scenario(
        grid, risk, origin, target, n_uavs=n_uavs, time_limit=grid.n_cells, name="paper"
    )
