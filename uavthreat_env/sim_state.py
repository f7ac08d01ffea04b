"""The state types of the simulation core: what its kernels read and write, with shapes and units.

Shapes: B episodes, m UAVs per episode, n cells, D directions per cell, K maps (row 0 the prior,
row e + 1 the map after scripted event e), E events, P patrol units, R belief rows.

* :class:`Rules`: the scalars of the dynamics (the simulator's resolved options);
* :class:`MapTables`: the per-map tables, the neighbour code, patrols and event triggers (read
  only; they do not grow with the batch);
* :class:`EpisodeState`: the state of B episodes x m UAVs, written in place by the kernels
  (:class:`~uavthreat_env.sim.BatchSim`'s state attributes are its fields);
* :class:`StepOutput`: what one kernel call reports, summed or OR-ed over its steps, and
  :class:`StepScratch`, its working memory;
* :class:`StepResult`: what :meth:`~uavthreat_env.sim.BatchSim.step` returns.

The kernels (:mod:`uavthreat_env.kernels`) take the first four as values, Jumanji style, but
called from Python they get each one as a plain tuple of its fields (``tuple(state)``) and
rebuild the NamedTuple first thing, which costs nothing compiled: numba types a NamedTuple
argument on every call from its class and field names (measured 2.5 us a step for these
types, half of a B = 1 step), a plain tuple in C. The outputs and the scratch travel as
stacked blocks (:func:`new_step_output`; (3, m) bool for :class:`StepScratch`), viewed as
their NamedTuples in the kernel: fewer arrays to allocate and unbox per step.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "UNDRAWN",
    "Rules",
    "MapTables",
    "EpisodeState",
    "StepOutput",
    "StepScratch",
    "StepResult",
    "new_episode_state",
    "new_step_output",
    "step_result",
    "state_bytes",
]

UNDRAWN = -1  # truth value of a cell whose presence is not drawn yet (lazy mode)


class Rules(NamedTuple):
    """The scalars of the dynamics (the options of :class:`~uavthreat_env.sim.BatchSim`)."""

    origin: int  # flat cell every UAV starts in
    target: int  # flat cell of arrival
    max_cycles: int  # time limit [steps]
    initial_heading: int  # direction index of every UAV at reset
    lazy: bool  # presences drawn on first entry (static threats, no reports)
    shared: bool  # beliefs are the maps' rows (no motion, reports or loss evidence)
    turn_limited: bool  # relative actions (left, straight, right), no hovering
    launch_interval: int  # UAV i waits in the origin while t < i * launch_interval [steps]
    reward_mode: int  # index in config.REWARD_MODES (individual, team, at_least_k)
    k_arrive: int  # the k of at_least_k [UAVs]
    w_arrival: float  # weight of the arrival term [reward per credited arrival]
    step_cost: float  # paid per step flown [reward per step]


class MapTables(NamedTuple):
    """Per-map tables and the grid's neighbour code, read only by the kernels.

    On maps of up to ``sim.MAP_COPY_BYTES`` the four probability tables are rows of one
    writable (4, K, n) copy (the kernels' fastest form); on larger maps they are read-only
    views of the scenario's :class:`~uavthreat_env.risk.RiskMap` fields (with one map), never
    copies. ``exposure`` follows the same form.
    """

    p_occupied: NDArray[np.float64]  # (K, n) P(E) of each map
    p_detect_threat: NDArray[np.float64]  # (K, n) P(D|E)
    p_detect_clear: NDArray[np.float64]  # (K, n) P(D|~E)
    p_kill_detect: NDArray[np.float64]  # (K, n) P(S|D)
    exposure: NDArray[np.float64]  # (K, n) -log(1 - P(S)) of an entry [nats], inf: P(S) = 1
    nb_code: NDArray[np.int32]  # (n,) bit k: direction k stays on the grid; >> PARITY_BIT: class
    nb_delta: NDArray[np.int64]  # (2, D) id offset of direction k by class (row parity) [cells];
    # (n, D), one class per cell, for a simulator restricted to a region (encode_region_neighbors)
    patrol_routes: NDArray[np.int64]  # (P, L) cyclic route of each patrol unit (zero padded)
    patrol_len: NDArray[np.int64]  # (P,) route lengths [steps]
    ev_step: NDArray[np.int64]  # (E,) step that triggers event e, -1: none [steps]
    ev_uav: NDArray[np.int64]  # (E,) UAV whose entry into ev_cell triggers event e
    ev_cell: NDArray[np.int64]  # (E,) cell that triggers event e, -1: none


class EpisodeState(NamedTuple):
    """The state of B episodes x m UAVs; the kernels write it in place (one array per field)."""

    position: NDArray[np.int64]  # (B, m) flat cell
    heading: NDArray[np.int64]  # (B, m) direction index (free kinematics: of the last move)
    flight_time: NDArray[np.int64]  # (B, m) steps flown [steps]
    active: NDArray[np.bool_]  # (B, m) in flight
    pending: NDArray[np.bool_]  # (B, m) lost in the origin at reset, reported by the first step
    arrived: NDArray[np.bool_]  # (B, m)
    neutralised: NDArray[np.bool_]  # (B, m)
    detected: NDArray[np.bool_]  # (B, m) ever detected
    crashed: NDArray[np.bool_]  # (B, m) lost under turn-limited kinematics
    exposure: NDArray[np.float64]  # (B, m) -log survival under the belief, origin included [nats]
    t: NDArray[np.int64]  # (B,) steps taken [steps]
    map_id: NDArray[np.int64]  # (B,) current map (0 = prior, e + 1 = after event e)
    n_arrived: NDArray[np.int64]  # (B,) UAVs arrived so far
    belief_row: NDArray[np.int64]  # (B,) row of the belief episode b holds (shared: a map's)
    done: NDArray[np.bool_]  # (B,) episode over
    truth: NDArray[np.int16]  # (B, n) threat units per cell; UNDRAWN: not drawn yet (lazy)
    fired: NDArray[np.bool_]  # (B, E) event e has fired
    belief_occ: NDArray[np.float64]  # (R, n) per-episode P(E) rows; (1, 1) while beliefs are shared


class StepOutput(NamedTuple):
    """What one kernel call reports (zeroed by the caller): rewards summed, flags OR-ed over
    its steps. Views of the blocks of :func:`new_step_output`; without the reward terms
    ``arrival`` and ``step_cost`` are ``reward`` itself and only it is written."""

    reward: NDArray[np.float64]  # (B, m) [reward]
    arrival: NDArray[np.float64]  # (B, m) the arrival term [reward]
    step_cost: NDArray[np.float64]  # (B, m) the step-cost term [reward]
    terms: bool  # arrival and step_cost are rows of their own
    terminated: NDArray[np.bool_]  # (B, m)
    truncated: NDArray[np.bool_]  # (B, m)
    arrived: NDArray[np.bool_]  # (B, m)
    neutralised: NDArray[np.bool_]  # (B, m)
    detected: NDArray[np.bool_]  # (B, m) detected on an entry of these steps
    invalid_move: NDArray[np.bool_]  # (B, m)
    crashed: NDArray[np.bool_]  # (B, m)
    report: NDArray[np.bool_]  # (B,) a report, event, loss or sensor reading changed the belief
    stepped: NDArray[np.bool_]  # (B,) the episode advanced


class StepScratch(NamedTuple):
    """Per-UAV flags of the episode step in progress: the kernels' working memory, (3, m)."""

    entered: NDArray[np.bool_]  # (m,) moved into a cell (or re-entered its own)
    finished: NDArray[np.bool_]  # (m,) left the mission (arrived, lost, or a loss reported)
    arrived_now: NDArray[np.bool_]  # (m,)


class StepResult(NamedTuple):
    """What happened in one :meth:`BatchSim.step` (fresh arrays every step).

    Per (B, m): ``reward`` float64; ``terminated`` (arrived or neutralised this step, including a
    loss at the origin reported by the first step); ``truncated`` (time limit this step);
    ``arrived``; ``neutralised``; ``detected`` (detected on this step's entry); ``invalid_move``
    (a masked move was taken; the UAV stayed, or under turn-limited kinematics was lost). Per
    (B,): ``report`` (a map report, event, fused loss or sensor reading changed the belief)
    and ``stepped`` (the episode advanced). Per (B, m), last: ``crashed`` (turn-limited kinematics only: lost this step
    because it took a masked move or was left without a legal one; see the module doc).
    ``reward_terms`` (T, B, m) float64: the value of each of ``REWARD_TERMS`` (arrival,
    step_cost, progress, exposure), summing to ``reward``; None unless the simulator was made
    with ``reward_terms=True`` (or a shaped config).
    """

    reward: NDArray[np.float64]
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    arrived: NDArray[np.bool_]
    neutralised: NDArray[np.bool_]
    detected: NDArray[np.bool_]
    invalid_move: NDArray[np.bool_]
    report: NDArray[np.bool_]
    stepped: NDArray[np.bool_]
    crashed: NDArray[np.bool_]
    reward_terms: NDArray[np.float64] | None


def new_episode_state(
    n_envs: int, n_uavs: int, n_cells: int, n_events: int, belief_occ: NDArray[np.float64]
) -> EpisodeState:
    """Zeroed state of ``n_envs`` episodes (truth UNDRAWN) holding the belief rows ``belief_occ``."""

    def per_uav(dtype: type) -> NDArray:
        return np.zeros((n_envs, n_uavs), dtype=dtype)

    def per_episode(dtype: type) -> NDArray:
        return np.zeros(n_envs, dtype=dtype)

    return EpisodeState(
        position=per_uav(np.int64),
        heading=per_uav(np.int64),
        flight_time=per_uav(np.int64),
        active=per_uav(np.bool_),
        pending=per_uav(np.bool_),
        arrived=per_uav(np.bool_),
        neutralised=per_uav(np.bool_),
        detected=per_uav(np.bool_),
        crashed=per_uav(np.bool_),
        exposure=per_uav(np.float64),
        t=per_episode(np.int64),
        map_id=per_episode(np.int64),
        n_arrived=per_episode(np.int64),
        belief_row=per_episode(np.int64),
        done=per_episode(np.bool_),
        truth=np.full((n_envs, n_cells), UNDRAWN, dtype=np.int16),
        fired=np.zeros((n_envs, n_events), dtype=bool),
        belief_occ=belief_occ,
    )


def new_step_output(
    reward_rows: int, n_envs: int, n_uavs: int
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """The zeroed blocks one kernel call fills, as the kernels take them (``out``):
    (``reward_rows``, B, m) float64 = (reward[, then each of REWARD_TERMS]), (7, B, m) bool =
    (terminated, truncated, arrived, neutralised, detected, invalid_move, crashed) and (2, B)
    bool = (report, stepped)."""
    return (
        np.zeros((reward_rows, n_envs, n_uavs), dtype=np.float64),
        np.zeros((7, n_envs, n_uavs), dtype=bool),
        np.zeros((2, n_envs), dtype=bool),
    )


def step_result(
    out: tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]], terms: bool
) -> StepResult:
    """The :class:`StepResult` of the filled blocks ``out`` (views, no copy)."""
    rew, flags, episode_flags = out
    return StepResult(rew[0], *flags[:6], *episode_flags, flags[6], rew[1:] if terms else None)


def state_bytes(
    n_envs: int, n_uavs: int, n_cells: int, *, per_episode_beliefs: bool = False, n_events: int = 0
) -> int:
    """Estimated bytes of the state a :class:`~uavthreat_env.sim.BatchSim` of this size
    allocates (upper bound).

    Per episode: the threat table ``truth`` (int16 per cell), a float64 belief row per cell
    when beliefs are per episode (moving threats or reports), one flag per event, ~48 bytes of
    counters; per UAV and episode ~128 bytes (position, heading, flight time, exposure, six
    flags, the step's outputs with every reward term, the shaping terms' copies). The per-map
    tables (views of the scenario's maps, 4 bytes per cell of neighbour codes) do not grow
    with the batch and are left out.
    """
    per_episode = 2 * n_cells + (8 * n_cells if per_episode_beliefs else 0) + n_events + 48
    return n_envs * (per_episode + 128 * n_uavs)
