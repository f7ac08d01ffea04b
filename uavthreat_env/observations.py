"""What a UAV observes of a :class:`~uavthreat_env.sim.BatchSim`.

Three observation kinds, selected by ``observation=`` in the environments:

``"grid"``  a ``(4, rows, cols)`` float32 image (hex grids in their offset layout); channels
            :data:`GRID_CHANNELS`: the belief P(S) (Eq. 2 on the commanders' belief), the UAV's
            own cell, the cells of its active teammates, the target cell.
``"local"`` an egocentric ``k x k`` window of the belief P(S) centred on the UAV (cells off the
            grid read 1, i.e. impassable), flattened, followed by the relative target vector
            ``(d_row / rows, d_col / cols)`` in [-1, 1]: ``k * k + 2`` float32 values, the same
            size on every map, so one policy can fly maps of any size.
``"egocentric"`` the whole map re-centred on the UAV: a ``(5, 2 rows - 1, 2 cols - 1)`` float32
            image (hex: ``2 cols`` columns, below; plus the identity channel and the heading
            planes of the paragraphs below, so ``(6, ...)`` under free kinematics) whose centre
            cell (:func:`egocentric_centre`) is the UAV's, so every cell of the map is in view from
            anywhere; channels :data:`EGOCENTRIC_CHANNELS`: those of ``"grid"`` (the own-cell
            channel is 1 at the centre only) and ``outside``, 1 on the padding (the image cells
            that show no map cell). The padding is marked twice, for two readers: its belief
            P(S) reads 1 (impassable, as in ``"local"``), so a planner-like network
            (the learned Bellman-Ford of ``baselines.networks.planner_vin``) routes around it with no special case; and
            ``outside`` tells it apart from a map cell whose belief is 1, which a CNN needs to
            find the map's border. A move is the same shift of the image wherever the UAV is
            (translation equivariance), which a CNN's convolutions exploit.

            Hex grids (pointy-top, "odd-r": odd map rows sit half a cell east) use the layout
            the map would have if the UAV sat on an even row: image rows at an odd distance from
            the centre row sit half a cell east of the others. Map cell ``(r, c)`` seen from
            the UAV's ``(r_u, c_u)`` lands at image row ``r - r_u + rows - 1`` and column
            ``c - c_u + cols - s``, with ``s = 1`` when ``r_u`` is odd and ``r`` even, else 0.
            The neighbours of the centre are then the same six image cells whatever the UAV's
            row; the column shift ``s`` needs one more column than a square grid, so hex images
            are ``(2 rows - 1) x 2 cols`` with the centre at ``(rows - 1, cols)``.

The action mask (D,) int8 (1 = legal move) goes next to it in the observation dict under
``"action_mask"``. Every call returns freshly allocated arrays (Gymnasium's determinism checks
are fooled by reused buffers).

Under turn-limited kinematics (``BatchSim(kinematics="turn-limited")``) the heading is
part of the UAV's state, so it is observed: ``"grid"`` gets ``D`` more channels after
:data:`GRID_CHANNELS`, constant planes that one-hot encode the heading (channel ``4 + k`` is 1
everywhere when the UAV flies direction ``k``; the planes keep the image a CNN input with values
in [0, 1]), and ``"local"`` gets the ``D`` one-hot values appended (``k * k + 2 + D`` values).
``"egocentric"`` gets the same ``D`` planes after :data:`EGOCENTRIC_CHANNELS` (channel
``5 + k``). The mask then has the 3 entries of the relative actions (left, straight, right).

Agent identity: the observation ends with the UAV's index ``i`` in a team of ``m``, so one
shared policy (parameter sharing) can send teammates different ways: the value
``(i + 1) / m`` in (0, 1], appended to ``"local"`` as one more value and to ``"grid"`` and
``"egocentric"`` as one more constant channel. One entry whatever the team size (not a one-hot
of length ``m``), so a policy trained on one team size still takes the observations of another
(the web simulator flies trained models on any team). A single UAV gets the constant 1.
"""

from __future__ import annotations

import numba
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from .config import OBSERVATIONS, SimConfig
from .errors import SimError
from .grid import Grid
from .sim import BatchSim
from .validation import check_int

__all__ = [
    "OBSERVATIONS",
    "GRID_CHANNELS",
    "EGOCENTRIC_CHANNELS",
    "N_IDENTITY",
    "egocentric_shape",
    "egocentric_centre",
    "check_observation",
    "observation_box",
    "observation_space",
    "state_space",
    "observations",
    "global_state",
    "batched_state",
]


GRID_CHANNELS = ("belief_p_kill", "own", "teammates", "target")
#: Channels of the ``"egocentric"`` image (module doc): the grid's, then the padding marker.
EGOCENTRIC_CHANNELS = (*GRID_CHANNELS, "outside")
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


def egocentric_shape(grid: Grid) -> tuple[int, int]:
    """``(height, width)`` of the ``"egocentric"`` image: ``(2 rows - 1, 2 cols - 1)``, hex
    grids one column more (module doc)."""
    extra = 1 if grid.kind == "hex" else 0
    return 2 * grid.rows - 1, 2 * grid.cols - 1 + extra


def egocentric_centre(grid: Grid) -> tuple[int, int]:
    """``(row, col)`` of the UAV's cell in the ``"egocentric"`` image: ``(rows - 1, cols - 1)``,
    hex grids ``(rows - 1, cols)`` (module doc)."""
    h, w = egocentric_shape(grid)
    return grid.rows - 1, w - grid.cols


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
    if kind == "egocentric":
        shape = (len(EGOCENTRIC_CHANNELS) + nh + ni, *egocentric_shape(grid))
        return spaces.Box(0.0, 1.0, shape=shape, dtype=np.float32)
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


#: Codes of the observation kinds in the kernel.
_KIND_CODE = {"grid": 0, "local": 1, "egocentric": 2}


@numba.njit(cache=True)
def _ego_index(cell, cr, cc, odd_u, hexg, cols, cr0, cc0, ew):
    """Flat index in the egocentric image of map ``cell`` seen from the UAV at ``(cr, cc)``
    (module doc: hex rows keep the layout of a UAV on an even row)."""
    rr = cell // cols
    c2 = cell - rr * cols
    shift = 1 if (hexg and odd_u and (rr & 1) == 0) else 0
    return (rr - cr + cr0) * ew + (c2 - cc + cc0 - shift)


@numba.njit(cache=True)
def _obs_kernel(
    kind,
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
    hexg,
    ego_h,
    ego_w,
    out,
    mask,
):
    N = pos.shape[0]
    m = position.shape[1]
    D = nb.shape[1]
    n = ps.shape[1]
    rows = n // cols
    n_ch = len(GRID_CHANNELS)
    ne = ego_h * ego_w
    cr0 = rows - 1  # the UAV's cell in the egocentric image
    cc0 = ego_w - cols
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
        if kind == 0:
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
        elif kind == 2:
            cr = c // cols
            cc = c - cr * cols
            odd_u = (cr & 1) == 1
            out_base = n_ch * ne  # the "outside" channel
            for y in range(ne):  # padding: belief 1 (impassable) and outside 1
                out[j, y] = 1.0
                out[j, out_base + y] = 1.0
            for x in range(n):
                y = _ego_index(x, cr, cc, odd_u, hexg, cols, cr0, cc0, ego_w)
                out[j, y] = ps[r, x]
                out[j, out_base + y] = 0.0
            out[j, ne + cr0 * ego_w + cc0] = 1.0
            e = episodes[j]
            for i in range(m):
                if i != uavs[j] and active[e, i]:
                    y = _ego_index(position[e, i], cr, cc, odd_u, hexg, cols, cr0, cc0, ego_w)
                    out[j, 2 * ne + y] = 1.0
            y = _ego_index(target, cr, cc, odd_u, hexg, cols, cr0, cc0, ego_w)
            out[j, 3 * ne + y] = 1.0
            if turn_limited:
                base = (n_ch + 1 + hdg[j]) * ne
                for y in range(ne):
                    out[j, base + y] = 1.0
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

    Returns ``(obs, mask)``: ``obs`` is (N, 5, rows, cols) for ``"grid"``, (N, 6, *
    :func:`egocentric_shape`) for ``"egocentric"`` and (N, k*k + 3) for ``"local"`` (the last
    channel / value: the agent identity; plus the D heading one-hot entries under turn-limited
    kinematics before it, see the module doc); ``mask`` is the (N, A) int8 action mask (1 where
    the move stays on the grid and enters a cell of belief P(S) < 1, the simulator's rule;
    A = D, or 3 relative actions).
    """
    grid = sim.grid
    code = _KIND_CODE.get(kind)
    if code is None:
        check_observation(kind, local_size)  # raises, naming the kind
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
    ego_h, ego_w = egocentric_shape(grid)
    if kind == "local":
        width = local_size * local_size + 2 + nh
        out = np.empty((N, width + ni), dtype=np.float32)
    else:
        channels = GRID_CHANNELS if kind == "grid" else EGOCENTRIC_CHANNELS
        hw = (grid.rows, grid.cols) if kind == "grid" else (ego_h, ego_w)
        image = (len(channels) + nh + ni, *hw)
        out = np.zeros((N, int(np.prod(image))), dtype=np.float32)
    _obs_kernel(
        code,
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
        grid.kind == "hex",
        ego_h,
        ego_w,
        out,
        mask,
    )
    # the agent identity (module doc), after what the kernel wrote
    if kind == "local":
        out[:, width] = ((uavs + 1) / m).astype(np.float32)
    else:
        out = out.reshape(N, *image)
        out[:, -1] = ((uavs + 1) / m).astype(np.float32)[:, None, None]
    return out, mask


def batched_state(sim: BatchSim, episodes: NDArray[np.int64] | None = None) -> NDArray[np.float32]:
    """(len, 2 + m, rows, cols) global state of the given episodes (default all), for
    centralised training: belief P(S), target, then one plane per UAV marking its cell while it
    flies (:func:`state_space`)."""
    idx = np.arange(sim.n_envs) if episodes is None else np.asarray(episodes, dtype=np.int64)
    N, m, n = len(idx), sim.n_uavs, sim.grid.n_cells
    out = np.zeros((N, 2 + m, n), dtype=np.float32)
    ps, row_of = _belief_rows(sim, idx)
    out[:, 0] = ps[row_of]
    out[:, 1, sim.target] = 1.0
    j, i = np.nonzero(sim.active[idx])
    out[j, 2 + i, sim.position[idx[j], i]] = 1.0
    return out.reshape(N, 2 + m, sim.grid.rows, sim.grid.cols)


def global_state(sim: BatchSim, b: int = 0) -> NDArray[np.float32]:
    """The (2 + m, rows, cols) global state of episode ``b``: belief P(S), target, active UAVs
    (one episode of :func:`batched_state`)."""
    hint = f"give an episode index in [0, {sim.n_envs})"
    b = check_int("b", b, 0, sim.n_envs - 1, hint=hint, error=SimError)
    return batched_state(sim, np.array([b], dtype=np.int64))[0]
