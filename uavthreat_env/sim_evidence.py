"""What the commanders learn in flight, fused into the per-episode beliefs by Eq. 1: a UAV's
loss (:func:`loss_posterior`, :func:`fuse_losses`) and a simulated map report
(:func:`fuse_map_report`). :class:`~uavthreat_env.sim.BatchSim` calls them between steps
(only when beliefs are per episode: ``state.belief_occ`` holds a row per episode).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .risk import occupancy_posterior
from .sim_state import EpisodeState, MapTables
from .sim_views import patrol_cells
from .threats import fuse_report

__all__ = ["loss_posterior", "fuse_losses", "fuse_map_report"]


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
