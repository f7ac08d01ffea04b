"""The argument checks of :class:`~uavthreat_env.sim.BatchSim`'s stepping API.

Each returns the argument in the form the kernels take or raises
:class:`~uavthreat_env.errors.SimError` naming it, its bad value and what to give instead.
Actions are directions under free kinematics and relative actions (0 left, 1 straight,
2 right) under turn-limited kinematics; ``n_actions`` is their number.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import SimError
from .validation import check_cell_ids

__all__ = [
    "action_word",
    "check_actions",
    "check_action_table",
    "check_episodes",
    "check_region",
    "moves_to",
]


def action_word(turn_limited: bool) -> str:
    """What an action is, for error messages."""
    return "relative actions (0 left, 1 straight, 2 right)" if turn_limited else "directions"


def check_actions(
    actions: ArrayLike, active: NDArray[np.bool_], n_actions: int, turn_limited: bool
) -> NDArray[np.int64]:
    """(B, m) int64 C-contiguous actions; out-of-range entries are an error only for the active
    UAVs (``active`` (B, m)), and are replaced by 0 for the others."""
    a = np.asarray(actions)
    if a.shape != active.shape:
        raise SimError(f"actions has shape {a.shape}: give a {active.shape} array of directions.")
    na = n_actions
    if a.dtype != np.int64:
        if a.dtype.kind not in "iu":
            raise SimError(
                f"actions has dtype {a.dtype}: give integer {action_word(turn_limited)} in [0, {na})."
            )
        a = a.astype(np.int64)
    if a.min() < 0 or a.max() >= na:
        # out-of-range entries are an error only for active UAVs; the others are ignored
        bad = active & ((a < 0) | (a >= na))
        if bad.any():
            b, i = map(int, np.argwhere(bad)[0])
            what = (
                "a relative action (0 left, 1 straight, 2 right)" if turn_limited else "a direction"
            )
            raise SimError(
                f"actions[{b}, {i}]={int(a[b, i])} is not {what}: give an int in [0, {na})."
            )
        a = np.where(active, a, 0)
    return np.ascontiguousarray(a)


def check_action_table(
    actions: ArrayLike, n_envs: int, n_uavs: int, n_actions: int, turn_limited: bool
) -> NDArray[np.int64]:
    """An open-loop table, (S, m) or (S, B, m), as (S, 1 or B, m) int64 C-contiguous."""
    a = np.asarray(actions)
    if a.ndim == 2:
        a = a[:, None, :]
    if a.ndim != 3 or a.shape[1] not in (1, n_envs) or a.shape[2] != n_uavs:
        raise SimError(
            f"actions has shape {np.shape(actions)}: give (S, {n_uavs}) or (S, {n_envs}, "
            f"{n_uavs}) directions."
        )
    na, word = n_actions, action_word(turn_limited)
    if a.dtype.kind not in "iu":
        raise SimError(f"actions has dtype {a.dtype}: give integer {word} in [0, {na}).")
    if a.size and (a.min() < 0 or a.max() >= na):
        raise SimError(
            f"actions has values in [{int(a.min())}, {int(a.max())}]: give {word} in [0, {na}) "
            "(pad finished UAVs with 0)."
        )
    return np.ascontiguousarray(a, dtype=np.int64)


def check_episodes(episodes: ArrayLike | None, n_envs: int) -> NDArray[np.bool_]:
    """The (B,) bool mask of the episodes to advance (None: all)."""
    if episodes is None:
        return np.ones(n_envs, dtype=bool)
    adv = np.asarray(episodes)
    if adv.shape != (n_envs,) or adv.dtype != np.bool_:
        raise SimError(f"episodes has shape {adv.shape}: give a ({n_envs},) bool mask or None.")
    return adv


def moves_to(
    next_cells: ArrayLike,
    position: NDArray[np.int64],
    heading: NDArray[np.int64],
    active: NDArray[np.bool_],
    neighbors: NDArray[np.int64],
    turn_limited: bool,
) -> NDArray[np.int64]:
    """The (B, m) actions that fly every active UAV from ``position`` to ``next_cells`` (0 for
    the others); ``neighbors`` (B, m, D) are the neighbours of ``position``."""
    nxt = np.asarray(next_cells)
    if nxt.shape != position.shape or nxt.dtype.kind not in "iu":
        raise SimError(
            f"next_cells has shape {nxt.shape} and dtype {nxt.dtype}: give a {position.shape} "
            "int array of flat cell ids."
        )
    hit = neighbors == nxt[..., None]  # (B, m, D)
    bad = active & ~hit.any(axis=-1)
    if bad.any():
        b, i = map(int, np.argwhere(bad)[0])
        raise SimError(
            f"next_cells[{b}, {i}]={int(nxt[b, i])} is not adjacent to UAV {i}'s cell "
            f"{int(position[b, i])}: give a neighbour cell."
        )
    k = hit.argmax(axis=-1)
    if turn_limited:
        k = (heading + 1 - k) % neighbors.shape[-1]  # the relative action that flies there
        bad = active & (k > 2)
        if bad.any():
            b, i = map(int, np.argwhere(bad)[0])
            raise SimError(
                f"next_cells[{b}, {i}]={int(nxt[b, i])} needs a turn of more than one direction "
                f"step from UAV {i}'s heading {int(heading[b, i])} (turn-limited kinematics): "
                "give the cell ahead or the one ahead to the left or right."
            )
    return np.where(active, k, 0)


def check_region(
    region: object, n_cells: int, origin: int, target: int, dynamic: bool
) -> NDArray[np.int64] | None:
    """The ``region`` option of :class:`~uavthreat_env.sim.BatchSim` as read-only sorted
    unique flat ids holding the origin and the target (None: the whole grid).

    The simulator then sizes its per-cell tables and per-episode state by the region, not the
    map, and numbers cells by their place in it (in ``position``, ``truth``, ``origin``,
    ``target`` and every view); a move out of the region is masked as a move off the grid.
    While no UAV tries to leave it and presences are drawn lazily (static threats without
    ``draw_all_threats``), the episodes, their random draws included, are the whole grid's:
    lazy draws are made per cell entered, never per map cell. ``dynamic`` (beliefs that change
    in flight: moving threats, reports, loss evidence, which act on the whole map) is refused.
    """
    if region is None:
        return None
    if dynamic:
        raise SimError(
            "region= needs static threats without reports or loss evidence (moving threats "
            "and reports act on the whole map): leave region=None."
        )
    cells = np.unique(check_cell_ids("region", region, n_cells, error=SimError))
    for name, c in (("origin", origin), ("target", target)):
        if not np.isin(c, cells):
            raise SimError(
                f"region does not hold the {name} cell {c}: give a region with the cells "
                "the UAVs can occupy, origin and target included."
            )
    cells.setflags(write=False)
    return cells
