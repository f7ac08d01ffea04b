"""Readouts of a simulator's state: belief P(S) (Eq. 2), legal moves, patrol cells, true threats.

Functions of the state types (:mod:`uavthreat_env.sim_state`) that
:class:`~uavthreat_env.sim.BatchSim`'s views call after checking their arguments; they only
read the state. ``idx`` is an int64 array of episode indices.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import SimError
from .kernels import decode_neighbors
from .sim_state import EpisodeState, MapTables
from .validation import check_int, is_int, try_asarray

__all__ = [
    "episode_index",
    "episode_ids",
    "belief_p_kill",
    "direction_mask",
    "relative_mask",
    "patrol_cells",
    "true_threats",
]


def episode_index(name: str, b: object, n_envs: int) -> int:
    """One episode index in ``[0, n_envs)`` (SimError naming ``name`` otherwise)."""
    return check_int(
        name, b, 0, n_envs - 1, hint=f"give an episode index in [0, {n_envs})", error=SimError
    )


def episode_ids(episodes: object, n_envs: int) -> NDArray[np.int64]:
    """Episode indices (an int, a sequence of ints, or None for all) as an int64 array."""
    if episodes is None:
        return np.arange(n_envs)
    if is_int(episodes):
        return np.array([episode_index("episodes", episodes, n_envs)], dtype=np.int64)
    idx = try_asarray(episodes)
    if idx is None or (idx.size and idx.dtype.kind not in "iu"):
        raise SimError(
            f"episodes={episodes!r} is not a sequence of episode indices: give ints in "
            f"[0, {n_envs}) or None (every episode)."
        )
    idx = idx.astype(np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= n_envs):
        bad = int(idx[(idx < 0) | (idx >= n_envs)][0])
        raise SimError(
            f"episodes has index {bad} outside [0, {n_envs}): give episode indices of "
            "this simulator."
        )
    return idx


def patrol_cells(tables: MapTables, t: int) -> NDArray[np.int64]:
    """Cells of the patrol units at step ``t``, shape (P,)."""
    if not tables.patrol_len.size:
        return np.zeros(0, dtype=np.int64)
    P = np.arange(tables.patrol_len.size)
    return tables.patrol_routes[P, t % tables.patrol_len]


def belief_p_kill(
    tables: MapTables,
    ps_table: NDArray[np.float64],
    state: EpisodeState,
    idx: NDArray[np.int64],
    shared: bool,
) -> NDArray[np.float64]:
    """Belief P(S) (Eq. 2) of the episodes ``idx``, shape (len, n); known patrol units count
    as present. With ``shared`` beliefs the rows are read from the per-map table ``ps_table``
    (read-only views when possible), else computed from the episodes' belief rows."""
    mid = state.map_id[idx]
    if shared:
        ps = ps_table[state.belief_row[idx]]
    else:
        bo = state.belief_occ[state.belief_row[idx]]
        pks, pdt, pdc = tables.p_kill_detect, tables.p_detect_threat, tables.p_detect_clear
        ps = np.clip(pks[mid] * (pdt[mid] * bo + pdc[mid] * (1.0 - bo)), 0.0, 1.0)
    if tables.patrol_len.size:
        ps = np.array(ps)
        for row, b in enumerate(idx):
            cells = patrol_cells(tables, int(state.t[b]))
            mb = mid[row]
            ps[row, cells] = np.clip(
                tables.p_kill_detect[mb, cells] * tables.p_detect_threat[mb, cells], 0.0, 1.0
            )
    return ps


def direction_mask(
    tables: MapTables,
    ps_table: NDArray[np.float64],
    blocked: NDArray[np.bool_] | None,
    state: EpisodeState,
    idx: NDArray[np.int64],
    shared: bool,
) -> NDArray[np.bool_]:
    """(N, m, D) legal moves by absolute direction of the episodes ``idx``: on the grid and into
    a cell of belief P(S) < 1. ``blocked`` (K, n), the cells each map makes impassable, is read
    instead of the belief while beliefs are shared and there are no patrols."""
    nb = decode_neighbors(tables.nb_code, tables.nb_delta, state.position[idx])  # (N, m, D)
    ok = nb >= 0
    safe_nb = np.where(ok, nb, 0)
    if shared and not tables.patrol_len.size:
        # one blocked-cell table per map, shared by all episodes: no per-episode copy
        rows = state.belief_row[idx][:, None, None]
        return ok & ~blocked[rows, safe_nb]
    ps = belief_p_kill(tables, ps_table, state, idx, shared)  # (N, n)
    return ok & (
        np.take_along_axis(ps, safe_nb.reshape(len(idx), -1), axis=1).reshape(nb.shape) < 1.0
    )


def relative_mask(
    full: NDArray[np.bool_], heading: NDArray[np.int64], n_directions: int
) -> NDArray[np.bool_]:
    """(N, m, 3) legal turn-limited actions from the direction mask ``full`` (N, m, D) and the
    headings (N, m): relative action a flies direction ``heading + 1 - a`` (left, straight,
    right)."""
    k = (heading[..., None] + 1 - np.arange(3)) % n_directions  # (N, m, 3)
    return np.take_along_axis(full, k, axis=-1)


def true_threats(tables: MapTables, state: EpisodeState, b: int) -> NDArray[np.int16]:
    """Threat units per cell of episode ``b`` (n,), patrols included; -1 = not drawn (lazy)."""
    out = state.truth[b].copy()
    for c in patrol_cells(tables, int(state.t[b])):
        out[c] = max(out[c], 0) + 1
    return out
