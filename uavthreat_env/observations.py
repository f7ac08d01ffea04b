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
are fooled by reused buffers). :func:`observations` builds them for any episodes and UAVs; an
adapter that observes one simulator every step keeps an :class:`ObservationBuilder`, which
resolves the layout once and fills all its queries in one compiled call.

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

import math
from typing import NamedTuple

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
    "ObservationBuilder",
    "ObsLayout",
    "ObsInputs",
    "global_state",
    "batched_state",
    "MAX_OBSERVATION_BYTES",
    "observation_bytes",
    "check_observation_memory",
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


def _obs_shape(kind: str, grid: Grid, local_size: int, kinematics: str) -> tuple[int, ...]:
    """Shape of one UAV's observation (module doc)."""
    extra = _n_heading(grid, kinematics) + N_IDENTITY  # heading one-hot, then the identity
    if kind == "grid":
        return (len(GRID_CHANNELS) + extra, grid.rows, grid.cols)
    if kind == "egocentric":
        return (len(EGOCENTRIC_CHANNELS) + extra, *egocentric_shape(grid))
    return (local_size * local_size + 2 + extra,)


#: Most bytes the observations of one step and their spaces may take (3 x the step's
#: observations: each is built every step, and the spaces' ``low`` and ``high`` are arrays of
#: its size; plus the global states): 2 GiB. Sizes above it are refused with a SimError before
#: anything is allocated (as the simulator's state is, ``sim.MAX_STATE_BYTES``): an
#: ``"egocentric"`` image grows with the map (96 MB per UAV on 1000 x 1000), a ``"local"``
#: window with ``local_size`` squared. Change this module constant on a bigger machine.
MAX_OBSERVATION_BYTES = 2 * 2**30


def observation_bytes(kind: str, grid: Grid, local_size: int = 7, kinematics: str = "free") -> int:
    """Bytes of one UAV's observation (float32, the shape of :func:`observation_box`)."""
    return 4 * math.prod(_obs_shape(kind, grid, local_size, kinematics))


def check_observation_memory(
    kind: str,
    grid: Grid,
    local_size: int,
    kinematics: str,
    n_envs: int,
    n_uavs: int,
    *,
    states: int = 0,
    state_hint: str = "",
    copies: int = 3,
) -> None:
    """SimError unless ``copies`` x (the observations of ``n_envs`` x ``n_uavs`` UAVs and
    ``states`` global states, :func:`batched_state`) fit in :data:`MAX_OBSERVATION_BYTES`.

    ``copies=3``: an adapter builds every observation each step, and its spaces hold a ``low``
    and a ``high`` array of the same size. The message names the size and what to do
    (``state_hint``: how to leave the states out).
    """
    one = observation_bytes(kind, grid, local_size, kinematics)
    n = n_envs * n_uavs
    one_state = 4 * (2 + n_uavs) * grid.n_cells
    need = copies * (n * one + states * one_state)
    if need <= MAX_OBSERVATION_BYTES:
        return
    what = f"observation={kind!r}"
    if kind == "local":
        what += f" with local_size={local_size}"
    fix = ""
    if 2 * n * one >= states * one_state:  # the observations matter: a smaller one helps
        fix = (
            "a smaller local_size (the window's side), "
            if kind == "local"
            else "observation='local' (a k x k window, the same size on any map), "
        )
    extra = ""
    if 2 * states * one_state >= n * one:  # worth naming
        extra = f" and {states} global state(s) of {one_state / 2**20:.1f} MiB{state_hint}"
    teams = f"{n_uavs} UAV{'s' * (n_uavs != 1)} x {n_envs} episode{'s' * (n_envs != 1)}"
    raise SimError(
        f"{what} on the {grid.rows} x {grid.cols} grid is {one / 2**20:.1f} MiB per UAV: "
        f"{teams}{extra}, with their spaces, need ~{need / 2**30:.1f} "
        f"GiB, above MAX_OBSERVATION_BYTES={MAX_OBSERVATION_BYTES / 2**30:g} GiB: give {fix}"
        "fewer UAVs or episodes (num_envs), or a smaller map."
    )


def observation_box(
    kind: str, grid: Grid, local_size: int = 7, kinematics: str = "free"
) -> spaces.Box:
    """The Box of the ``"observation"`` entry for ``kind`` (and ``kinematics``); a size whose
    ``low`` and ``high`` arrays exceed :data:`MAX_OBSERVATION_BYTES` raises SimError."""
    check_observation_memory(kind, grid, local_size, kinematics, 1, 1, copies=2)
    shape = _obs_shape(kind, grid, local_size, kinematics)
    if kind != "local":
        return spaces.Box(0.0, 1.0, shape=shape, dtype=np.float32)
    k2 = local_size * local_size
    low = np.zeros(shape, dtype=np.float32)
    low[k2 : k2 + 2] = -1.0  # the relative target vector
    return spaces.Box(low, np.ones(shape, dtype=np.float32), dtype=np.float32)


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
    if _shared_rows(sim):
        return sim.p_kill_table, sim.belief_row[episodes]
    return sim.belief_p_kill(episodes), np.arange(len(episodes))


def _shared_rows(sim: BatchSim) -> bool:
    """Whether every episode reads its belief from the per-map table (no motion, reports or
    patrols): then nothing is copied per episode."""
    return bool(sim.shared_belief and not sim.scenario.patrols)


#: Options of the observation kernels: compiled without numba's runtime (NRT), they pass their
#: arrays and views on without reference counting (an atomic increment and decrement per array
#: and helper call: half as much time again for three "grid" observations of the §8 map); they
#: allocate nothing.
_NO_NRT = {"cache": True, "_nrt": False}

#: Codes of the observation kinds in the kernel.
_KIND_CODE = {"grid": 0, "local": 1, "egocentric": 2}


class ObsLayout(NamedTuple):
    """The scalars of the observation kernel: the map, the kind, the team (fixed per builder)."""

    kind: int  # _KIND_CODE: 0 grid, 1 local, 2 egocentric
    local_size: int  # k of "local" [cells]
    rows: int  # [cells]
    cols: int  # [cells]
    hexg: bool  # hex grid (odd-r layout, module doc)
    turn_limited: bool  # relative actions; the heading is observed
    ego_h: int  # egocentric image height [cells]
    ego_w: int  # egocentric image width [cells]
    target: int  # flat id of the target cell
    n_uavs: int  # m, for the identity value (i + 1) / m
    rows_per_query: bool  # ObsInputs.ps has one row per query j (else one per map)


class ObsInputs(NamedTuple):
    """The arrays the observation kernel reads: N queries (episode ``episodes[j]``, UAV
    ``uavs[j]``) of a simulator of B episodes x m UAVs on n cells, D directions."""

    ps: NDArray[np.float64]  # (R, n) belief P(S): the maps' rows (R = K), or per query (R = N)
    belief_row: NDArray[np.int64]  # (B,) row of ps of each episode (unused if rows_per_query)
    position: NDArray[np.int64]  # (B, m) cell of each UAV
    heading: NDArray[np.int64]  # (B, m) direction index of each UAV
    active: NDArray[np.bool_]  # (B, m) the UAV flies
    neighbors: NDArray[np.int64]  # (n, D) neighbour per direction, -1 off the grid
    episodes: NDArray[np.int64]  # (N,) episode of query j
    uavs: NDArray[np.int64]  # (N,) UAV of query j


@numba.njit(**_NO_NRT)
def _ego_index(cell, cr, cc, odd_u, hexg, cols, cr0, cc0, ew):
    """Flat index in the egocentric image of map ``cell`` seen from the UAV at ``(cr, cc)``
    (module doc: hex rows keep the layout of a UAV on an even row)."""
    rr = cell // cols
    c2 = cell - rr * cols
    shift = 1 if (hexg and odd_u and (rr & 1) == 0) else 0
    return (rr - cr + cr0) * ew + (c2 - cc + cc0 - shift)


@numba.njit(**_NO_NRT)
def _mask_row(lay, inp, r, c, h, mask_j):
    """The action mask of a UAV in cell ``c`` with heading ``h`` reading belief row ``r``."""
    nb, ps = inp.neighbors, inp.ps
    D = nb.shape[1]
    if lay.turn_limited:  # relative actions: 0 = left (+1 step), 1 = straight, 2 = right
        for a in range(3):
            nxt = nb[c, (h + 1 - a + D) % D]
            mask_j[a] = 1 if (nxt >= 0 and ps[r, nxt] < 1.0) else 0
    else:
        for k in range(D):
            nxt = nb[c, k]
            mask_j[k] = 1 if (nxt >= 0 and ps[r, nxt] < 1.0) else 0


@numba.njit(**_NO_NRT)
def _grid_row(lay, inp, j, r, c, h, ident, o):
    """The "grid" image of query j, flattened into ``o`` (every value written; slice
    assignments, which compile to vector stores)."""
    ps = inp.ps
    n = ps.shape[1]
    nh = inp.neighbors.shape[1] if lay.turn_limited else 0
    base = len(GRID_CHANNELS) * n
    for x in range(n):
        o[x] = ps[r, x]
    o[n:base] = 0.0
    o[n + c] = 1.0
    e, u = inp.episodes[j], inp.uavs[j]
    for i in range(lay.n_uavs):
        if i != u and inp.active[e, i]:
            o[2 * n + inp.position[e, i]] = 1.0
    o[3 * n + lay.target] = 1.0
    o[base : base + nh * n] = 0.0  # constant one-hot planes of the heading
    if nh:
        o[base + h * n : base + (h + 1) * n] = 1.0
    o[base + nh * n :] = ident


@numba.njit(**_NO_NRT)
def _egocentric_row(lay, inp, j, r, c, h, ident, o):
    """The "egocentric" image of query j, flattened into ``o`` (every value written)."""
    ps = inp.ps
    n = ps.shape[1]
    nh = inp.neighbors.shape[1] if lay.turn_limited else 0
    cols, ew = lay.cols, lay.ego_w
    ne = lay.ego_h * ew
    cr0 = lay.rows - 1  # the UAV's cell in the egocentric image
    cc0 = ew - cols
    cr = c // cols
    cc = c - cr * cols
    odd_u = (cr & 1) == 1
    n_ch = len(GRID_CHANNELS)
    out_base = n_ch * ne  # the "outside" channel
    o[:ne] = 1.0  # padding: belief 1 (impassable) and outside 1
    o[ne:out_base] = 0.0
    o[out_base : out_base + ne] = 1.0
    for x in range(n):
        y = _ego_index(x, cr, cc, odd_u, lay.hexg, cols, cr0, cc0, ew)
        o[y] = ps[r, x]
        o[out_base + y] = 0.0
    o[ne + cr0 * ew + cc0] = 1.0
    e, u = inp.episodes[j], inp.uavs[j]
    for i in range(lay.n_uavs):
        if i != u and inp.active[e, i]:
            y = _ego_index(inp.position[e, i], cr, cc, odd_u, lay.hexg, cols, cr0, cc0, ew)
            o[2 * ne + y] = 1.0
    y = _ego_index(lay.target, cr, cc, odd_u, lay.hexg, cols, cr0, cc0, ew)
    o[3 * ne + y] = 1.0
    base = (n_ch + 1) * ne
    o[base : base + nh * ne] = 0.0  # the heading planes
    if nh:
        o[base + h * ne : base + (h + 1) * ne] = 1.0
    o[base + nh * ne :] = ident


@numba.njit(**_NO_NRT)
def _local_row(lay, inp, r, c, h, ident, o):
    """The "local" window, target vector, heading one-hot and identity, into ``o``."""
    ps = inp.ps
    rows, cols = lay.rows, lay.cols
    half = lay.local_size // 2
    cr = c // cols
    cc = c - cr * cols
    x = 0
    for dr in range(-half, half + 1):
        for dc in range(-half, half + 1):
            rr = cr + dr
            c2 = cc + dc
            if 0 <= rr < rows and 0 <= c2 < cols:
                o[x] = ps[r, rr * cols + c2]
            else:
                o[x] = 1.0  # off the grid reads as impassable
            x += 1
    tr = lay.target // cols
    tc = lay.target - tr * cols
    o[x] = (tr - cr) / max(rows - 1, 1)
    o[x + 1] = (tc - cc) / max(cols - 1, 1)
    x += 2
    if lay.turn_limited:
        for k in range(inp.neighbors.shape[1]):
            o[x] = 1.0 if k == h else 0.0
            x += 1
    o[x] = ident


@numba.njit(**_NO_NRT)
def _obs_kernel(lay, inp, out, mask):
    """Write the observation ``out[j]`` (every value) and the action mask ``mask[j]`` of every
    query j of ``inp`` (:class:`ObsInputs`) under ``lay`` (:class:`ObsLayout`); ``out`` is
    (N, F) float32 (F: the flat size of one observation), ``mask`` (N, A) int8."""
    for j in range(out.shape[0]):
        e, u = inp.episodes[j], inp.uavs[j]
        r = j if lay.rows_per_query else inp.belief_row[e]
        c = inp.position[e, u]
        h = inp.heading[e, u]
        ident = (u + 1) / lay.n_uavs  # the agent identity (module doc)
        _mask_row(lay, inp, r, c, h, mask[j])
        if lay.kind == 0:
            _grid_row(lay, inp, j, r, c, h, ident, out[j])
        elif lay.kind == 2:
            _egocentric_row(lay, inp, j, r, c, h, ident, out[j])
        else:
            _local_row(lay, inp, r, c, h, ident, out[j])


@numba.njit(**_NO_NRT)
def _obs_entry(lay, inp, out, mask):
    """:func:`_obs_kernel` called with the fields of its NamedTuples as plain tuples: numba
    types a plain tuple argument in about a third of the time of a NamedTuple (0.20 against
    0.63 us for the 11 layout fields), and the two together were a tenth of a ParallelEnv step."""
    _obs_kernel(ObsLayout(*lay), ObsInputs(*inp), out, mask)


class ObservationBuilder:
    """Observations of the UAVs of one :class:`BatchSim` for one observation kind.

    What does not change between steps (the kind's layout, shapes, the neighbour table) is
    resolved once here, so a call costs one compiled kernel run over all the queries and the
    allocation of the two fresh result arrays: the adapters keep one builder per simulator.

    Parameters
    ----------
    sim : BatchSim
    kind : {"grid", "local", "egocentric"}
    local_size : int
        Odd window size k of ``"local"``.
    states : int
        Global states (:func:`batched_state`) the adapter also builds per step;
        ``state_hint`` says in an error how to leave them out.

    Raises SimError (:func:`check_observation_memory`) when the observations of every UAV of
    ``sim``, the spaces an adapter makes for them and ``states`` exceed
    :data:`MAX_OBSERVATION_BYTES`: adapters build their builder before their spaces.
    """

    def __init__(
        self,
        sim: BatchSim,
        kind: str = "grid",
        local_size: int = 7,
        *,
        states: int = 0,
        state_hint: str = "",
    ) -> None:
        if kind not in _KIND_CODE or not (
            type(local_size) is int and local_size >= 1 and local_size % 2 == 1
        ):
            kind, local_size = check_observation(kind, local_size)  # raises, naming the value
        check_observation_memory(
            kind,
            sim.grid,
            local_size,
            sim.kinematics,
            sim.n_envs,
            sim.n_uavs,
            states=states,
            state_hint=state_hint,
        )
        self.sim = sim
        self.kind, self.local_size = kind, local_size
        grid = sim.grid
        #: Shape of one UAV's observation (the Box of :func:`observation_box`).
        self.shape: tuple[int, ...] = _obs_shape(kind, grid, local_size, sim.kinematics)
        self._size = math.prod(self.shape)
        self._n_actions = sim.n_actions
        self._shared = _shared_rows(sim)
        ego_h, ego_w = egocentric_shape(grid)
        self._layout = tuple(
            ObsLayout(  # a plain tuple for the kernel (see _obs_entry)
                _KIND_CODE[kind],
                local_size,
                grid.rows,
                grid.cols,
                grid.kind == "hex",
                bool(sim.turn_limited),
                ego_h,
                ego_w,
                int(sim.target),
                sim.n_uavs,
                not self._shared,
            )
        )
        self._neighbors = sim.neighbors

    def __call__(
        self, episodes: NDArray[np.int64], uavs: NDArray[np.int64]
    ) -> tuple[NDArray[np.float32], NDArray[np.int8]]:
        """``(obs, mask)`` of UAV ``uavs[j]`` of episode ``episodes[j]`` (int64 C-contiguous
        arrays of one length N) for every j, freshly allocated (see :func:`observations`)."""
        sim = self.sim
        N = len(episodes)
        ps = sim.p_kill_table if self._shared else sim.belief_p_kill(episodes)
        obs = np.empty((N, *self.shape), np.float32)
        mask = np.empty((N, self._n_actions), np.int8)
        # the fields of ObsInputs, in its order (see _obs_entry)
        inputs = (
            ps,
            sim.belief_row,
            sim.position,
            sim.heading,
            sim.active,
            self._neighbors,
            episodes,
            uavs,
        )
        _obs_entry(self._layout, inputs, obs.reshape(N, self._size), mask)
        return obs, mask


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
    A = D, or 3 relative actions). Code that observes the same simulator every step keeps an
    :class:`ObservationBuilder` instead (this makes one per call).
    """
    build = ObservationBuilder(sim, kind, local_size)
    episodes = np.ascontiguousarray(episodes, dtype=np.int64)
    uavs = np.ascontiguousarray(uavs, dtype=np.int64)
    if episodes.ndim != 1 or uavs.shape != episodes.shape:
        raise SimError(
            f"episodes and uavs have shapes {episodes.shape} and {uavs.shape}: give two 1-D "
            "arrays of one length (query j observes UAV uavs[j] of episode episodes[j])."
        )
    for name, index, size in (("episodes", episodes, sim.n_envs), ("uavs", uavs, sim.n_uavs)):
        if index.size and not (-size <= index.min() and index.max() < size):
            raise SimError(
                f"{name} has values in [{index.min()}, {index.max()}]: give indices in [0, {size})."
            )
    return build(episodes, uavs)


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
