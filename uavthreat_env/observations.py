"""What a UAV observes of a :class:`~uavthreat_env.sim.BatchSim`.

Two observation kinds, selected by ``observation=`` in the environments:

``"grid"``  a ``(4, rows, cols)`` float32 image (hex grids in their offset layout); channels
            :data:`GRID_CHANNELS`: the belief P(S) (Eq. 2 on the commanders' belief), the UAV's
            own cell, the cells of its active teammates, the target cell.
``"local"`` an egocentric ``k x k`` window of the belief P(S) centred on the UAV (cells off the
            grid read 1, i.e. impassable), flattened, followed by the relative target vector
            ``(d_row / rows, d_col / cols)`` in [-1, 1]: ``k * k + 2`` float32 values, the same
            size on every map, so one policy can fly maps of any size.

The action mask (D,) int8 (1 = legal move) goes next to it in the observation dict under
``"action_mask"``. Every call returns freshly allocated arrays (Gymnasium's determinism checks
are fooled by reused buffers).

Under turn-limited kinematics (``BatchSim(kinematics="turn-limited")``) the heading is
part of the UAV's state, so it is observed: ``"grid"`` gets ``D`` more channels after
:data:`GRID_CHANNELS`, constant planes that one-hot encode the heading (channel ``4 + k`` is 1
everywhere when the UAV flies direction ``k``; the planes keep the image a CNN input with values
in [0, 1]), and ``"local"`` gets the ``D`` one-hot values appended (``k * k + 2 + D`` values).
The mask then has the 3 entries of the relative actions (left, straight, right).

Agent identity: the observation ends with the UAV's index ``i`` in a team of ``m``, so one
shared policy (parameter sharing) can send teammates different ways: the value
``(i + 1) / m`` in (0, 1], appended to ``"local"`` as one more value and to ``"grid"`` as one
more constant channel. One entry whatever the team size (not a one-hot of length ``m``), so a
policy trained on one team size still takes the observations of another (the web simulator
flies trained models on any team). A single UAV gets the constant 1.
"""

from __future__ import annotations

import numba
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from .config import OBSERVATIONS, SimConfig
from .grid import Grid
from .sim import BatchSim

__all__ = [
    "OBSERVATIONS",
    "GRID_CHANNELS",
    "N_IDENTITY",
    "check_observation",
    "observation_box",
    "observation_space",
    "state_space",
    "observations",
    "global_state",
]


GRID_CHANNELS = ("belief_p_kill", "own", "teammates", "target")
#: Entries of the agent identity (module doc): one value / channel, whatever the team size.
N_IDENTITY = 1


def check_observation(observation: object, local_size: object) -> tuple[str, int]:
    """Validate ``observation`` and ``local_size`` (an odd int >= 1) as :class:`SimConfig` does;
    return them."""
    cfg = SimConfig(observation=observation, local_size=local_size)  # type: ignore[arg-type]
    return cfg.observation, cfg.local_size


def _n_heading(grid: Grid, kinematics: str) -> int:
    """Number of heading one-hot entries: D under turn-limited kinematics, else 0."""
    return grid.max_degree if kinematics == "turn-limited" else 0


def observation_box(
    kind: str, grid: Grid, local_size: int = 7, kinematics: str = "free"
) -> spaces.Box:
    """The Box of the ``"observation"`` entry for ``kind`` (and ``kinematics``)."""
    nh = _n_heading(grid, kinematics)
    ni = N_IDENTITY
    if kind == "grid":
        return spaces.Box(
            0.0, 1.0, shape=(len(GRID_CHANNELS) + nh + ni, grid.rows, grid.cols), dtype=np.float32
        )
    k2 = local_size * local_size
    low = np.concatenate([np.zeros(k2), [-1.0, -1.0], np.zeros(nh + ni)]).astype(np.float32)
    high = np.ones(k2 + 2 + nh + ni, dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def observation_space(
    kind: str, grid: Grid, local_size: int = 7, kinematics: str = "free"
) -> spaces.Dict:
    """``Dict({"observation": Box, "action_mask": Box(0, 1, (A,), int8)})`` of one UAV.

    ``A`` is ``grid.max_degree`` (free kinematics) or 3 (turn-limited: left, straight, right).
    """
    n_actions = 3 if kinematics == "turn-limited" else grid.max_degree
    return spaces.Dict(
        {
            "observation": observation_box(kind, grid, local_size, kinematics),
            "action_mask": spaces.Box(0, 1, shape=(n_actions,), dtype=np.int8),
        }
    )


def state_space(grid: Grid, n_uavs: int) -> spaces.Box:
    """Global state for centralised training: belief P(S), target, then one channel per UAV."""
    return spaces.Box(0.0, 1.0, shape=(2 + n_uavs, grid.rows, grid.cols), dtype=np.float32)


def _belief_rows(
    sim: BatchSim, episodes: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Belief P(S) rows and the row of each of ``episodes``: while beliefs are shared these are the
    simulator's per-map rows (no per-episode copy), otherwise one row per episode."""
    if sim.shared_belief and not sim.scenario.patrols:
        return sim.p_kill_table, sim.belief_row[episodes]
    return sim.belief_p_kill(episodes), np.arange(len(episodes))


@numba.njit(cache=True)
def _obs_kernel(
    kind_grid,
    local_size,
    ps,
    row_of,
    pos,
    episodes,
    uavs,
    position,
    active,
    nb,
    target,
    cols,
    turn_limited,
    hdg,
    out,
    mask,
):
    N = pos.shape[0]
    m = position.shape[1]
    D = nb.shape[1]
    n = ps.shape[1]
    rows = n // cols
    n_ch = len(GRID_CHANNELS)
    for j in range(N):
        r = row_of[j]
        c = pos[j]
        if turn_limited:  # relative actions: 0 = left (+1 step), 1 = straight, 2 = right
            h = hdg[j]
            for a in range(3):
                nxt = nb[c, (h + 1 - a + D) % D]
                mask[j, a] = 1 if (nxt >= 0 and ps[r, nxt] < 1.0) else 0
        else:
            for k in range(D):
                nxt = nb[c, k]
                mask[j, k] = 1 if (nxt >= 0 and ps[r, nxt] < 1.0) else 0
        if kind_grid:
            for x in range(n):
                out[j, x] = ps[r, x]
            out[j, n + c] = 1.0
            e = episodes[j]
            for i in range(m):
                if i != uavs[j] and active[e, i]:
                    out[j, 2 * n + position[e, i]] = 1.0
            out[j, 3 * n + target] = 1.0
            if turn_limited:  # a constant one-hot plane of the heading
                base = (n_ch + hdg[j]) * n
                for x in range(n):
                    out[j, base + x] = 1.0
        else:
            half = local_size // 2
            cr = c // cols
            cc = c - cr * cols
            x = 0
            for dr in range(-half, half + 1):
                for dc in range(-half, half + 1):
                    rr = cr + dr
                    c2 = cc + dc
                    if 0 <= rr < rows and 0 <= c2 < cols:
                        out[j, x] = ps[r, rr * cols + c2]
                    else:
                        out[j, x] = 1.0  # off the grid reads as impassable
                    x += 1
            tr = target // cols
            tc = target - tr * cols
            out[j, x] = (tr - cr) / max(rows - 1, 1)
            out[j, x + 1] = (tc - cc) / max(cols - 1, 1)
            if turn_limited:
                for k in range(D):
                    out[j, x + 2 + k] = 1.0 if k == hdg[j] else 0.0


def observations(
    sim: BatchSim,
    episodes: NDArray[np.int64],
    uavs: NDArray[np.int64],
    kind: str = "grid",
    local_size: int = 7,
) -> tuple[NDArray[np.float32], NDArray[np.int8]]:
    """Observations of UAV ``uavs[j]`` of episode ``episodes[j]`` for every j (fresh arrays).

    Returns ``(obs, mask)``: ``obs`` is (N, 5, rows, cols) for ``"grid"`` and (N, k*k + 3)
    for ``"local"`` (the last channel / value: the agent identity; plus the D heading
    one-hot entries under turn-limited kinematics before it, see the module doc); ``mask`` is the (N, A) int8 action mask (1 where the move stays on the grid and
    enters a cell of belief P(S) < 1, the simulator's rule; A = D, or 3 relative actions).
    """
    grid = sim.grid
    episodes = np.ascontiguousarray(episodes, dtype=np.int64)
    uavs = np.ascontiguousarray(uavs, dtype=np.int64)
    N = len(episodes)
    ps, row_of = _belief_rows(sim, episodes)
    pos = sim.position[episodes, uavs]
    hdg = sim.heading[episodes, uavs]
    nh = _n_heading(grid, sim.kinematics)
    m = sim.n_uavs
    ni = N_IDENTITY
    mask = np.empty((N, sim.n_actions), dtype=np.int8)
    if kind == "grid":
        n_ch = len(GRID_CHANNELS) + nh + ni
        out = np.zeros((N, n_ch * grid.n_cells), dtype=np.float32)
    else:
        width = local_size * local_size + 2 + nh
        out = np.empty((N, width + ni), dtype=np.float32)
    _obs_kernel(
        kind == "grid",
        local_size,
        ps,
        row_of,
        pos,
        episodes,
        uavs,
        sim.position,
        sim.active,
        sim.neighbors,
        sim.target,
        grid.cols,
        sim.turn_limited,
        hdg,
        out,
        mask,
    )
    # the agent identity (module doc), after what the kernel wrote
    if kind == "grid":
        out = out.reshape(N, n_ch, grid.rows, grid.cols)
        out[:, -1] = ((uavs + 1) / m).astype(np.float32)[:, None, None]
    else:
        out[:, width] = ((uavs + 1) / m).astype(np.float32)
    return out, mask


def global_state(sim: BatchSim, b: int = 0) -> NDArray[np.float32]:
    """The (2 + m, rows, cols) global state of episode ``b``: belief P(S), target, active UAVs."""
    grid = sim.grid
    n = grid.n_cells
    out = np.zeros((2 + sim.n_uavs, n), dtype=np.float32)
    out[0] = sim.belief_p_kill_of(b)
    out[1, sim.target] = 1.0
    for i in range(sim.n_uavs):
        if sim.active[b, i]:
            out[2 + i, sim.position[b, i]] = 1.0
    return out.reshape(2 + sim.n_uavs, grid.rows, grid.cols)
