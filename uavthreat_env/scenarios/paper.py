"""The map of §8 (Figures 6.5, 6.6 and 6.9) and its dynamic variant (Figures 6.7 and 6.8).

``paper``          :func:`paper_section8`, the 30x30 map of §8.
``paper-dynamic``  :func:`paper_dynamic`: the §8 map (:func:`paper_section8`)
                   with one scripted map change (:class:`~uavthreat_env.scenario.MapEvent`)
                   reported during the flight.

The paper reports the change "when the UAV was in cell (23, 22)" (Figure 6.7) and, in a second
run, in cell (21, 17) (Figure 6.8), 1-based, on its own initial c = 0 path. Our §8 map is not
the paper's (the paper gives no data), and its c = 0 optimum is a plateau of zero-risk routes:
the Bellman-Ford plan is one arbitrary member of it (on seed 0 it runs along the region's edge,
row 30 then column 1, 1-based) and passes neither cell, nor does any of the shortest zero-risk
routes. A trigger "UAV 0 enters (23, 22)" would then never fire. So by default the event is
triggered by time: at step ``t* = max(|d_row|, |d_col|)``, the number of moves from the origin
to the report cell on the 8-connected grid, i.e. exactly when a UAV flying a shortest route
through the report cell is in it (``t* = 8`` for (23, 22), ``13`` for (21, 17)); on seed 0 the
c = 0 plan is then at its point nearest to the report cell ((30, 22) and (30, 17)). The
paper's literal trigger is ``trigger="cell"``.

The change: two new threats (adversaries that moved) close the zero-risk gaps at both ends of
the long band of area 0, so every zero-risk detour of the initial map (whichever of the tied
routes was planned) is cut ahead of the UAV, and the replanned safest path has to cross the
band where it is weakest: it visibly differs from the dashed initial plan.
"""

from __future__ import annotations

import math

import numpy as np

from ..grid import SquareGrid
from ..risk import RiskMap
from ..scenario import MapEvent, Scenario, ScenarioError
from ..validation import check_choice, check_int_pair
from .areas import ThreatArea, paint_areas
from .common import check_model, scenario_rng

__all__ = ["paper_section8", "paper_dynamic", "DYNAMIC_AREAS", "REPORT_CELLS", "TRIGGERS"]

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


#: The 1-based report cells of the paper: Figure 6.7 and Figure 6.8.
REPORT_CELLS = {"fig6_7": (23, 22), "fig6_8": (21, 17)}
TRIGGERS = ("step", "cell")

# The new threats of the event, (x, y) = (col + 0.5, row + 0.5) [m] on the unit-cell grid:
# rectangles over 0-based rows 24-29 x cols 0-4 (the gap between the band's upper end and the
# region's left edge) and rows 0-6 x cols 26-29 (the gap at its lower end). With the band
# they form a wall across the region; the band (P(S) < 0.3) stays its cheapest crossing.
DYNAMIC_AREAS = (
    ThreatArea((2.5, 27.0), (2.5, 3.0), 0.0, 0.5, 0.9, shape="rectangle"),
    ThreatArea((28.0, 3.5), (2.0, 3.5), 0.0, 0.5, 0.9, shape="rectangle"),
)


def _report_cell(report_cell: object, rows: int, cols: int) -> tuple[int, int]:
    """Validate a 1-based ``(row, col)`` and return it 0-based."""
    r, c = check_int_pair(
        "report_cell",
        report_cell,
        "a (row, col) pair of ints: give 1-based ints, e.g. (23, 22)",
        error=ScenarioError,
    )
    if not (1 <= r <= rows and 1 <= c <= cols):
        raise ScenarioError(
            f"report_cell={report_cell!r} is outside the {rows}x{cols} map: rows run 1..{rows} and "
            f"cols 1..{cols} (1-based, as in the paper)."
        )
    return r - 1, c - 1


def paper_dynamic(
    seed: int = 0,
    report_cell: tuple[int, int] = REPORT_CELLS["fig6_7"],
    trigger: str = "step",
    model: str = "latent",
    n_uavs: int = 1,
) -> Scenario:
    """The §8 map with a change of the map reported during the flight (Figures 6.7, 6.8).

    The prior is :func:`~uavthreat_env.scenarios.paper_section8` ``(seed, model, n_uavs)``.
    One :class:`MapEvent` replaces it by the prior plus :data:`DYNAMIC_AREAS` (two threat
    areas, P(S_i) uniform in [0.5, 0.9), drawn from the same seed after the prior's draws),
    which close the two zero-risk routes round the ends of the band (module docstring).

    Parameters
    ----------
    seed : int
        Seed of the uniform draws of the map and of the new threats.
    report_cell : (row, col)
        1-based, as in the paper: (23, 22) for Figure 6.7, (21, 17) for Figure 6.8.
    trigger : {"step", "cell"}
        ``"step"`` (default): the report arrives at step ``t* = max(|d_row|, |d_col|)``, the
        moves from the origin to ``report_cell`` (when a UAV on a shortest route through the
        cell is in it; it fires whatever the UAVs fly). ``"cell"``: when UAV 0 enters
        ``report_cell`` (the paper's wording; never fires if UAV 0 does not pass the cell).
    model : {"latent", "independent"}
    n_uavs : int

    Examples
    --------
    >>> sc = paper_dynamic()
    >>> sc.name, sc.events[0].step, paper_dynamic(report_cell=(21, 17)).events[0].step
    ('paper-dynamic', 8, 13)
    """
    check_choice("trigger", trigger, TRIGGERS, error=ScenarioError)
    rng = scenario_rng(seed)
    base = paper_section8(rng, model=model, n_uavs=n_uavs)  # consumes the prior's draws of rng
    grid = base.grid
    r, c = _report_cell(report_cell, grid.rows, grid.cols)
    cell = grid.index(r, c)
    if cell == base.origin_cell:
        raise ScenarioError(
            f"report_cell={report_cell!r} is the origin: a report there is the prior; give a "
            "cell the UAV reaches later."
        )
    p_new = np.maximum(base.risk.p_kill, paint_areas(grid, DYNAMIC_AREAS, rng))
    p_new[[base.origin_cell, base.target_cell]] = 0.0
    new_risk = RiskMap.from_kill_probability(grid, p_new, base.risk.model or model)
    if trigger == "step":
        o_row, o_col = base.origin
        event = MapEvent(new_risk, step=max(abs(r - o_row), abs(c - o_col)))
    else:
        event = MapEvent(new_risk, uav=0, cell=cell)
    return base.replace(name="paper-dynamic", events=(event,))
