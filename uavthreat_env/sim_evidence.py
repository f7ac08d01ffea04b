"""What the commanders learn in flight, fused into the per-episode beliefs by Eq. 1: a UAV's
loss (:func:`loss_posterior`, :func:`fuse_losses`), a simulated map report
(:func:`fuse_map_report`) and the UAVs' own sensor readings of the cells around them
(:func:`fuse_sensing`, footprint :func:`sensor_offsets`). :class:`~uavthreat_env.sim.BatchSim`
calls them between steps (only when beliefs are per episode: ``state.belief_occ`` holds a row
per episode). Reports and sensing share one Eq. 1 update,
:func:`~uavthreat_env.threats.fuse_report`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .grid import Grid
from .risk import occupancy_posterior
from .sim_state import EpisodeState, MapTables
from .sim_views import patrol_cells
from .threats import fuse_report

__all__ = [
    "loss_posterior",
    "fuse_losses",
    "fuse_map_report",
    "Sensor",
    "make_sensor",
    "sensor_offsets",
    "sensor_footprint",
    "fuse_sensing",
    "BELIEF_BELOW_ONE",
]


def loss_posterior(p_occupied: float, p_loss_if_threat: float, p_loss_if_clear: float) -> float:
    """P(E_j | a UAV was lost in j): the belief after one loss, fused by Eq. 1.

    The loss is a reading X of cell j whose likelihoods are those of the kill model,
    ``P(X | E_j) = p_loss_if_threat`` (P(S|D) P(D|E)) and ``P(X | ~E_j) = p_loss_if_clear``
    (P(S|D) P(D|~E)). Alone, under the reference prior 1/2, it gives
    ``P(E_j | X) = a / (a + c)``, which Eq. 1
    (:func:`~uavthreat_env.risk.occupancy_posterior` with ``prior=0.5``) fuses with the
    current belief: the result is Bayes' rule, ``p a / (p a + (1 - p) c)``. A loss that the
    model makes impossible (``a = c = 0``) or a belief of 0 or 1 that the loss cannot move
    leaves the belief as it is; a certain reading against a certain belief (``c = 0`` where
    ``p = 0``) lets the truth win (``p`` becomes 1).

    Examples
    --------
    >>> round(loss_posterior(0.4, 0.81, 0.045), 4)   # 0.4 * 0.81 / (0.324 + 0.6 * 0.045)
    0.9231
    >>> loss_posterior(0.4, 1.0, 0.0)                 # the latent model: the threat is there
    1.0
    """
    a, c, p = float(p_loss_if_threat), float(p_loss_if_clear), float(p_occupied)
    if a + c <= 0.0:
        return p
    reading = a / (a + c)  # reading_posterior of a detection with rates a and c
    if reading == 1.0 and p == 0.0:
        return 1.0  # the loss happened, so the cell was not clear: the truth wins
    if p in (0.0, 1.0):  # a certain belief: Eq. 1 cannot move it
        return p
    return float(occupancy_posterior(np.array([[p], [reading]]), prior=0.5)[0])


def fuse_losses(
    lost: NDArray[np.bool_],
    map_before: NDArray[np.int64],
    t_before: NDArray[np.int64],
    tables: MapTables,
    state: EpisodeState,
) -> NDArray[np.bool_]:
    """Fuse this step's losses ``lost`` (B, m) into the beliefs (Eq. 1, :func:`loss_posterior`).

    A UAV lost in cell j is a detection report on j with the likelihoods of the kill model
    of the map the entry was made under (``map_before``, at step ``t_before``): P(loss | E_j)
    = P(S|D) P(D|E), P(loss | ~E_j) = P(S|D) P(D|~E). Several losses in one cell are
    independent reports (each entry draws its own detection given E_j). A cell holding a known
    patrol unit at the entry learns nothing (the patrol explains the loss). Returns the (B,)
    episodes whose belief changed.
    """
    changed = np.zeros(lost.shape[0], dtype=bool)
    for b, i in np.argwhere(lost):
        j = int(state.position[b, i])
        mid = int(map_before[b])
        if tables.patrol_len.size and np.any(patrol_cells(tables, int(t_before[b])) == j):
            continue
        kill = float(tables.p_kill_detect[mid, j])
        r = int(state.belief_row[b])
        old = float(state.belief_occ[r, j])
        new = loss_posterior(
            old,
            kill * float(tables.p_detect_threat[mid, j]),
            kill * float(tables.p_detect_clear[mid, j]),
        )
        if new != old:
            state.belief_occ[r, j] = new
            changed[b] = True
    return changed


def fuse_map_report(
    rows: NDArray[np.int64],
    tables: MapTables,
    state: EpisodeState,
    p_detect: float,
    p_false_alarm: float,
    rng: np.random.Generator,
) -> None:
    """Fuse a simulated reading of every cell of the true field of the episodes ``rows`` into
    their beliefs (Eq. 1, :func:`~uavthreat_env.threats.fuse_report`); known patrol cells
    learn nothing."""
    known = np.zeros((len(rows), state.truth.shape[1]), dtype=bool)
    for k, b in enumerate(rows):  # known patrol cells: the report adds nothing there
        known[k, patrol_cells(tables, int(state.t[b]))] = True
    br = state.belief_row[rows]
    state.belief_occ[br] = fuse_report(
        state.belief_occ[br],
        state.truth[rows] > 0,
        p_detect,
        p_false_alarm,
        rng,
        known=known,
    )


#: The highest belief an uncertain sensor's readings give (``fuse_sensing``): its P(S) stays
#: below 1, so the cell stays passable, with an Eq. 6 link weight of about 27.6 nats.
BELIEF_BELOW_ONE = 1.0 - 1e-12


class Sensor(NamedTuple):
    """The UAVs' own sensor (``SimConfig.sensor_radius`` and its rates) on one grid."""

    offsets: NDArray[np.int64]  # (2, F, 2) (d_row, d_col) of the F cells in reach, by row parity
    rows: int  # grid shape [cells]
    cols: int
    p_detect: float  # P(D|E) of one reading
    p_false_alarm: float  # P(D|~E) of one reading


def make_sensor(grid: Grid, radius: int, p_detect: float, p_false_alarm: float) -> Sensor | None:
    """The :class:`Sensor` of ``radius`` [cells] on ``grid`` (None when ``radius`` is 0)."""
    if radius <= 0:
        return None
    offsets = sensor_offsets(np.asarray(grid.offsets), radius)
    return Sensor(offsets, grid.rows, grid.cols, float(p_detect), float(p_false_alarm))


def sensor_offsets(grid_offsets: NDArray[np.int64], radius: int) -> NDArray[np.int64]:
    """(2, F, 2) offsets (d_row, d_col) of the cells within ``radius`` moves of a cell of
    each row parity: the grid distance its moves define (Chebyshev on square-8, Manhattan on
    square-4, the hex distance on hex), by breadth-first search over ``grid_offsets``
    (``Grid.offsets``, (2, D, 2) by row parity). The cell itself comes first.

    On the bounded grid the reach of a cell is these offsets clipped to the region: a
    shortest walk between two cells of the region never needs to leave it.

    Examples
    --------
    >>> from uavthreat_env import HexGrid, SquareGrid
    >>> sensor_offsets(SquareGrid(3, 3).offsets, 1).shape    # the 3x3 block, both parities
    (2, 9, 2)
    >>> sensor_offsets(HexGrid(3, 3).offsets, 2).shape[1]     # 1 + 6 + 12
    19
    """
    out = []
    for parity in (0, 1):
        seen = {(0, 0)}
        order = [(0, 0)]
        frontier = [(0, 0)]
        for _ in range(radius):
            nxt = []
            for dr, dc in frontier:
                for mr, mc in grid_offsets[(parity + dr) % 2]:
                    cell = (dr + int(mr), dc + int(mc))
                    if cell not in seen:
                        seen.add(cell)
                        nxt.append(cell)
            order += sorted(nxt)
            frontier = nxt
        out.append(order)
    if len(out[0]) != len(out[1]):  # no grid of this project has parity-dependent reach
        raise ValueError(f"the reach of radius {radius} differs between row parities.")
    return np.asarray(out, dtype=np.int64).reshape(2, len(out[0]), 2)


def sensor_footprint(
    sensor: Sensor, cells: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """The cells each of ``cells`` (N,) senses: ``(reach (N, F) flat ids, inside (N, F))``;
    entries outside the region are ``inside = False`` (their id is the sensing cell's own)."""
    r, c = np.divmod(cells, sensor.cols)
    off = sensor.offsets[r % 2]  # (N, F, 2)
    rr = r[:, None] + off[..., 0]
    cc = c[:, None] + off[..., 1]
    inside = (rr >= 0) & (rr < sensor.rows) & (cc >= 0) & (cc < sensor.cols)
    reach = np.where(inside, rr * sensor.cols + cc, cells[:, None])
    return reach, inside


def fuse_sensing(
    stepped: NDArray[np.bool_],
    tables: MapTables,
    state: EpisodeState,
    sensor: Sensor,
    rng: np.random.Generator,
) -> NDArray[np.bool_]:
    """Fuse one sensor reading of every cell within reach of every active UAV of the
    ``stepped`` (B,) episodes into their beliefs (Eq. 1, :func:`~uavthreat_env.threats.fuse_report`,
    the update of map reports); returns the (B,) episodes whose belief changed.

    :class:`~uavthreat_env.sim.BatchSim` calls it at reset and after every step, after the
    threats moved and before a report (the UAVs read the field they will fly next). The reach
    is the grid distance of :func:`sensor_offsets`. A reading is D with P(D|E) where the
    episode's true field has a threat, P(D|~E) where not; P(S) follows from the new P(E) by
    Eq. 2 wherever it is read. The belief row is the episode's, shared by its team. UAV after
    UAV: cells two UAVs reach get two independent readings, fused one after the other. A UAV
    waiting to take off reads from the origin; a lost or arrived one reads nothing. Known
    patrol cells learn nothing (as in a report).
    """
    changed = np.zeros(stepped.shape[0], dtype=bool)
    patrols = bool(tables.patrol_len.size)
    for i in range(state.position.shape[1]):
        rows = np.flatnonzero(stepped & state.active[:, i])
        if not rows.size:
            continue
        reach, inside = sensor_footprint(sensor, state.position[rows, i])
        br = np.broadcast_to(state.belief_row[rows][:, None], reach.shape)
        known = ~inside
        if patrols:
            for k, b in enumerate(rows):
                known[k] |= np.isin(reach[k], patrol_cells(tables, int(state.t[b])))
        old = state.belief_occ[br, reach]
        new = fuse_report(
            old,
            state.truth[rows[:, None], reach] > 0,
            sensor.p_detect,
            sensor.p_false_alarm,
            rng,
            known=known,
        )
        if sensor.p_false_alarm > 0.0:
            # no reading of this sensor is a certain detection: a belief below 1 stays below it
            # (rounding would otherwise make a cell impassable, P(S) = 1, after ~20 readings D)
            new = np.where(old < 1.0, np.minimum(new, BELIEF_BELOW_ONE), new)
        write = ~known  # each sensed cell once per UAV; cells outside the region are not written
        state.belief_occ[br[write], reach[write]] = new[write]
        changed[rows] |= ((new != old) & write).any(axis=1)
    return changed
