"""The numba kernels of the batched simulation core (:class:`uavthreat_env.sim.BatchSim`).

One step of B episodes x m UAVs (:func:`step_kernel`) and the reset of some episodes
(:func:`reset_kernel`); the model is described in :mod:`uavthreat_env.sim`, the state types in
:mod:`uavthreat_env.sim_state`. A UAV's entry into a cell (exposure, lazy presence draw,
detection, kill; Eq. 2, 3) is decided by :func:`entry_exposure` and :func:`draw_entry`, which
both kernels use, over the scalar helpers :func:`belief_exposure`, :func:`entry_presence` and
:func:`entry_detection`.

The kernels and their helpers take the NamedTuples of :mod:`uavthreat_env.sim_state`
(``rules``, ``tables``, ``state``, ``out``, ``scratch``). From Python each comes as a plain
tuple of its fields (see that module for why) and is rebuilt first thing. Everything here is
compiled without numba's runtime (:data:`NO_NRT`, as the planners' kernels are): with it,
every compiled call that passes arrays, inlined or not, a NamedTuple of them too, counts
references per array and call, an atomic increment and decrement each (measured 3-9 ns an
array; a UAV's whole step in Monte Carlo takes ~8 ns), which is why the kernels used to be
two long functions over scalar-only helpers; without it arrays pass as plain pointers and the
helpers cost what the same code written in the loop would (measured: turn-limited steps at
B = 1024 ran 3x faster once :func:`dead_end` lost its reference counting). The price: no
function here may allocate an array (it would not compile).

All inputs are validated in Python (BatchSim) before these are called. The neighbour table is
compact (:func:`encode_neighbors`): bit k of ``nb_code[c]`` says whether direction k stays on
the grid, the bits from :data:`PARITY_BIT` up give the cell's offset class (its row parity),
and the neighbour is ``c + nb_delta[class, k]``: 4 bytes per cell where an (n, D) int64 table
takes 8 D (64 on square-8, 256 MB on a 2000 x 2000 map). A simulator restricted to a region of
the grid (:func:`encode_region_neighbors`, Monte Carlo of fixed paths) numbers the region's
cells 0..n-1 and gives each cell a class of its own: the same kernels then step the region.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from .grid import Grid
from .risk import kill_probability
from .sim_state import UNDRAWN, EpisodeState, MapTables, Rules, StepOutput, StepScratch
from .threats import uniform

__all__ = [
    "NO_NRT",
    "PARITY_BIT",
    "encode_neighbors",
    "encode_region_neighbors",
    "decode_neighbors",
    "patrol_at",
    "exposure_of",
    "belief_exposure",
    "entry_presence",
    "entry_detection",
    "entry_exposure",
    "draw_entry",
    "dead_end",
    "fire_event",
    "reset_kernel",
    "step_kernel",
]

#: ``numba.njit`` options of the kernels and their helpers: cached, compiled without numba's
#: runtime (NRT), so array arguments pass without reference counting (module doc). The same
#: options as ``planners.kernels.NO_NRT``.
NO_NRT = {"cache": True, "_nrt": False}
PARITY_BIT = 8  # nb_code[c] >> PARITY_BIT is the offset class of c (bits 0..D-1: valid directions)


def encode_neighbors(grid: Grid) -> tuple[NDArray[np.int32], NDArray[np.int64]]:
    """The compact neighbour table of ``grid`` the kernels read: ``(nb_code, nb_delta)``.

    ``nb_code`` (n,) int32: bit k is set where direction k of the cell stays on the grid, and
    ``nb_code >> PARITY_BIT`` is the cell's row parity; ``nb_delta`` (2, D) int64: the flat-id
    offset ``d_row * cols + d_col`` of direction k by row parity. Built from
    :attr:`Grid.offsets` row block by row block, without :attr:`Grid.neighbors` (an (n, D)
    int64 table) and with temporaries of a few (rows / 2, cols) blocks. The same neighbours as
    ``grid.neighbors`` (:func:`decode_neighbors` gives that table back).
    """
    rows, cols = grid.rows, grid.cols
    off = np.asarray(grid.offsets, dtype=np.int64)  # (2, D, 2) = (d_row, d_col) by parity
    d = off.shape[1]
    if d > PARITY_BIT:
        raise ValueError(f"grid has {d} directions: the compact neighbour table holds at most 8.")
    code = np.empty((rows, cols), dtype=np.int32)
    c = np.arange(cols, dtype=np.int64)[None, :]
    for parity in (0, 1):
        r = np.arange(parity, rows, 2, dtype=np.int64)[:, None]
        block = np.full((r.shape[0], cols), parity << PARITY_BIT, dtype=np.int32)
        for k, (dr, dc) in enumerate(off[parity].tolist()):
            inside = (r + dr >= 0) & (r + dr < rows) & (c + dc >= 0) & (c + dc < cols)
            block |= inside.astype(np.int32) << k
        code[parity::2] = block
    delta = off[:, :, 0] * cols + off[:, :, 1]
    return code.reshape(-1), np.ascontiguousarray(delta)


def encode_region_neighbors(
    grid: Grid, cells: NDArray[np.int64]
) -> tuple[NDArray[np.int32], NDArray[np.int64]]:
    """The compact neighbour table of the region ``cells`` of ``grid`` (sorted unique flat ids),
    its cells renumbered ``0..n-1`` in that order: ``(nb_code, nb_delta)`` as
    :func:`encode_neighbors` gives them, but with one offset class per cell.

    ``nb_code[j] >> PARITY_BIT == j``, bit k is set where direction k of ``cells[j]`` leads to
    a cell of the region, and ``nb_delta`` (n, D) int64 holds the offset of region ids
    ``i - j`` of that neighbour ``cells[i]`` (0 where there is none). A move out of the region
    is therefore masked as a move off the grid is. Costs O(n D), whatever the grid's size.

    Examples
    --------
    >>> from uavthreat_env.grid import SquareGrid
    >>> code, delta = encode_region_neighbors(SquareGrid(3, 3), np.array([0, 4, 8]))
    >>> nb = decode_neighbors(code, delta, np.arange(3))  # region ids, -1: none in the region
    >>> nb[:, 1].tolist(), int((nb >= 0).sum())  # direction 1 is (d_row, d_col) = (1, 1)
    ([1, 2, -1], 4)
    """
    cells = np.asarray(cells, dtype=np.int64)
    n = cells.shape[0]
    if n >= 2 ** (31 - PARITY_BIT):
        raise ValueError(
            f"region has {n} cells: the compact neighbour table numbers at most "
            f"{2 ** (31 - PARITY_BIT) - 1}; simulate the whole grid instead."
        )
    off = np.asarray(grid.offsets, dtype=np.int64)  # (2, D, 2) = (d_row, d_col) by parity
    d = off.shape[1]
    if d > PARITY_BIT:
        raise ValueError(f"grid has {d} directions: the compact neighbour table holds at most 8.")
    r, c = np.divmod(cells, grid.cols)
    o = off[r % 2]  # (n, D, 2)
    nr, nc = r[:, None] + o[..., 0], c[:, None] + o[..., 1]
    inside = (nr >= 0) & (nr < grid.rows) & (nc >= 0) & (nc < grid.cols)
    flat = np.where(inside, nr * grid.cols + nc, -1)
    pos = np.minimum(np.searchsorted(cells, flat), max(n - 1, 0))
    in_region = inside & (cells[pos] == flat)
    own = np.arange(n, dtype=np.int64)
    delta = np.where(in_region, pos - own[:, None], 0)
    bits = (in_region.astype(np.int64) << np.arange(d, dtype=np.int64)).sum(axis=1)
    code = (own << PARITY_BIT) | bits
    return code.astype(np.int32), np.ascontiguousarray(delta, dtype=np.int64)


def decode_neighbors(
    nb_code: NDArray[np.int32], nb_delta: NDArray[np.int64], cells: NDArray[np.integer]
) -> NDArray[np.int64]:
    """``grid.neighbors[cells]`` from the compact table, shape ``cells.shape + (D,)`` (-1 off the grid)."""
    w = nb_code[cells][..., None]
    k = np.arange(nb_delta.shape[1])
    nxt = np.asarray(cells, dtype=np.int64)[..., None] + nb_delta[w >> PARITY_BIT, k]
    return np.where((w >> k) & 1, nxt, -1)


#: Eq. 2 compiled for the kernels (the one implementation is :func:`uavthreat_env.risk.kill_probability`)
kill_probability_nb = numba.njit(cache=True, inline="always")(kill_probability)


@numba.njit(**NO_NRT)
def patrol_at(c, t, patrol_routes, patrol_len):
    """Is a patrol unit in cell ``c`` at step ``t`` (patrol p sits at ``route[t % len]``)?"""
    for p in range(patrol_len.shape[0]):
        if patrol_routes[p, t % patrol_len[p]] == c:
            return True
    return False


@numba.njit(cache=True)
def exposure_of(ps):
    """-log(1 - P(S)) (the Eq. 5 term of one entry) [nats]; inf where P(S) = 1."""
    if ps >= 1.0:
        return np.inf
    return -math.log1p(-ps)


@numba.njit(cache=True, inline="always")
def belief_exposure(patrol, bo, pdt, pdc, pks):
    """Belief -log(1 - P(S)) of one entry (Eq. 2, 3) [nats], inf for a masked cell (P(S) = 1),
    from the cell's belief P(E) ``bo`` (a known patrol unit counts as present) and its P(D|E),
    P(D|~E), P(S|D)."""
    return exposure_of(kill_probability_nb(1.0 if patrol else bo, pdt, pdc, pks))


@numba.njit(cache=True, inline="always")
def entry_presence(po, lazy):
    """Presence of a threat in a cell a UAV enters when it needs no memory: lazily, a cell of
    P(E) ``po`` 0 or 1 is never drawn (returns 0 or 1); otherwise -1, and the caller reads the
    episode's stored truth, drawing and storing it on the first entry of any UAV of the
    episode (shared afterwards). Reading the truth (B, n) only when needed keeps the step out
    of its cache lines for the many certain cells."""
    if lazy and (po <= 0.0 or po >= 1.0):
        return 1 if po >= 1.0 else 0
    return -1


@numba.njit(cache=True, inline="always")
def entry_detection(st, patrol, pdt, pdc):
    """P(D) of one entry: P(D|E) if a threat (or a known patrol unit) is there, else P(D|~E).
    The caller draws one uniform u when P(D) > 0: detected if ``u < P(D)``, neutralised if
    ``u < P(D) P(S|D)`` (so the entry kills with P(S) of Eq. 2)."""
    return pdt if (st > 0 or patrol) else pdc


@numba.njit(**NO_NRT, inline="always")
def entry_exposure(c, t, row, mid, shared, tables, belief_occ):
    """``(patrol, exposure)`` of entering cell ``c`` at step ``t``: whether a known patrol unit
    is there, and the belief -log(1 - P(S)) of the entry (Eq. 2, 3) [nats], inf where the cell
    is masked (P(S) = 1), under belief row ``row`` and map ``mid``."""
    tb = tables
    patrol = tb.patrol_len.shape[0] > 0 and patrol_at(c, t, tb.patrol_routes, tb.patrol_len)
    if shared and not patrol:  # one exposure table per map, shared by the episodes
        return patrol, tb.exposure[row, c]
    # shared beliefs pass no belief rows: a patrol cell's P(E) is 1 anyway
    bo = 1.0 if patrol or shared else belief_occ[row, c]
    pdt, pdc, pks = tb.p_detect_threat[mid, c], tb.p_detect_clear[mid, c], tb.p_kill_detect[mid, c]
    return patrol, belief_exposure(patrol, bo, pdt, pdc, pks)


@numba.njit(**NO_NRT, inline="always")
def draw_entry(b, c, mid, patrol, lazy, tables, truth, rs):
    """``(detected, killed)`` of one entry into cell ``c`` of episode ``b`` under map ``mid``
    (Eq. 2): the presence (stored in ``truth`` on the episode's first draw of the cell), then,
    when P(D) > 0, one uniform u: detected if ``u < P(D)``, killed if ``u < P(D) P(S|D)``."""
    po = tables.p_occupied[mid, c]
    present = entry_presence(po, lazy)
    if present < 0:
        present = truth[b, c]
        if present < 0:  # the first entry of any UAV of the episode draws it
            present = 1 if uniform(rs) < po else 0
            truth[b, c] = present
    pd = entry_detection(
        present, patrol, tables.p_detect_threat[mid, c], tables.p_detect_clear[mid, c]
    )
    if pd > 0.0:
        u = uniform(rs)
        if u < pd:
            return True, u < pd * tables.p_kill_detect[mid, c]
    return False, False


@numba.njit(**NO_NRT, inline="always")
def dead_end(c, h, t, row, mid, shared, tables, belief_occ):
    """Turn-limited kinematics: are all three relative moves from cell ``c`` at heading ``h``
    masked at time ``t`` (off the grid or into a cell of belief P(S) = 1)?"""
    d = tables.nb_delta.shape[1]
    w = tables.nb_code[c]
    for a in range(3):
        k = (h + 1 - a + d) % d
        if (w >> k) & 1:  # on the grid
            nxt = c + tables.nb_delta[w >> PARITY_BIT, k]
            if entry_exposure(nxt, t, row, mid, shared, tables, belief_occ)[1] < np.inf:
                return False
    return True


@numba.njit(**NO_NRT)
def fire_event(b, new_mid, rules, tables, state, rs):
    """Episode ``b`` switches to map ``new_mid``: the truth of the cells whose P(E) changed is
    redrawn from it (lazily: forgotten), and the belief becomes the map."""
    pocc, st = tables.p_occupied, state
    old = st.map_id[b]
    n = pocc.shape[1]
    for c in range(n):
        if pocc[old, c] != pocc[new_mid, c]:
            if rules.lazy:
                st.truth[b, c] = UNDRAWN
            else:
                st.truth[b, c] = 1 if uniform(rs) < pocc[new_mid, c] else 0
    st.map_id[b] = new_mid
    if rules.shared:
        st.belief_row[b] = new_mid
    else:
        r = st.belief_row[b]
        for c in range(n):
            st.belief_occ[r, c] = pocc[new_mid, c]


@numba.njit(**NO_NRT, inline="always")
def clear_episode(b, rules, tables, state, rs):
    """Episode ``b`` back to step 0 under the prior: counters, belief, truth (drawn unless
    lazy), events (those of step 0 fire) and every UAV in the origin at ``initial_heading``."""
    rl, st, pocc = rules, state, tables.p_occupied
    n = pocc.shape[1]
    st.t[b] = 0
    st.done[b] = False
    st.n_arrived[b] = 0
    st.map_id[b] = 0
    if rl.shared:
        st.belief_row[b] = 0
    else:
        r = st.belief_row[b]
        for c in range(n):
            st.belief_occ[r, c] = pocc[0, c]
    if rl.lazy:
        for c in range(n):
            st.truth[b, c] = UNDRAWN
    else:
        for c in range(n):
            st.truth[b, c] = 1 if uniform(rs) < pocc[0, c] else 0
    for e in range(st.fired.shape[1]):
        st.fired[b, e] = False
    for e in range(tables.ev_step.shape[0]):
        if tables.ev_step[e] == 0 and not st.fired[b, e]:
            st.fired[b, e] = True
            fire_event(b, e + 1, rl, tables, st, rs)
    for i in range(st.position.shape[1]):
        st.position[b, i] = rl.origin
        st.heading[b, i] = rl.initial_heading
        st.active[b, i] = True
        st.pending[b, i] = False
        st.arrived[b, i] = False
        st.neutralised[b, i] = False
        st.detected[b, i] = False
        st.crashed[b, i] = False
        st.exposure[b, i] = 0.0
        st.flight_time[b, i] = 0


@numba.njit(**NO_NRT)
def reset_kernel(mask, rules, tables, state, rs):
    """Reset the episodes where ``mask`` (B,) is True; every UAV enters the origin (Eq. 3
    includes it) and may be neutralised there, or lost there under turn-limited kinematics.

    ``rules``, ``tables``, ``state``: plain tuples of the fields of :class:`Rules`,
    :class:`MapTables` and :class:`EpisodeState`; ``rs`` (4,) uint64 the generator state.
    """
    rl, tb, st = Rules(*rules), MapTables(*tables), EpisodeState(*state)
    c = rl.origin
    for b in range(st.position.shape[0]):
        if not mask[b]:
            continue
        clear_episode(b, rl, tb, st, rs)
        mid = st.map_id[b]
        row = st.belief_row[b]
        patrol, ex = entry_exposure(c, 0, row, mid, rl.shared, tb, st.belief_occ)
        for i in range(st.position.shape[1]):  # the origin is entered at reset (Eq. 3)
            st.exposure[b, i] += ex
            det, killed = draw_entry(b, c, mid, patrol, rl.lazy, tb, st.truth, rs)
            if det:
                st.detected[b, i] = True
            if killed:  # neutralised at the origin: reported by the first step
                st.active[b, i] = False
                st.pending[b, i] = True
                st.neutralised[b, i] = True
            if (
                rl.turn_limited
                and st.active[b, i]
                and dead_end(c, rl.initial_heading, 0, row, mid, rl.shared, tb, st.belief_occ)
            ):  # no relative move out of the origin: lost at the start (reported by step 1)
                st.active[b, i] = False
                st.pending[b, i] = True
                st.crashed[b, i] = True


@numba.njit(**NO_NRT, inline="always")
def step_output(out):
    """The :class:`StepOutput` views of the blocks ``out`` of
    :func:`~uavthreat_env.sim_state.new_step_output`."""
    reward_rows, flags, episode_flags = out
    terms = reward_rows.shape[0] >= 3  # rows: the reward, then (when wanted) each term
    return StepOutput(
        reward_rows[0],
        reward_rows[1] if terms else reward_rows[0],
        reward_rows[2] if terms else reward_rows[0],
        terms,
        flags[0],
        flags[1],
        flags[2],
        flags[3],
        flags[4],
        flags[5],
        flags[6],
        episode_flags[0],
        episode_flags[1],
    )


@numba.njit(**NO_NRT, inline="always")
def pay_step(b, i, rules, out):
    """UAV ``i`` of episode ``b`` pays the step cost of one step flown."""
    out.reward[b, i] -= rules.step_cost
    if out.terms:
        out.step_cost[b, i] -= rules.step_cost


@numba.njit(**NO_NRT, inline="always")
def move_uav(b, i, k, t, mid, row, rules, tables, state, out, scratch, rs):
    """UAV ``i`` of episode ``b`` (active, launched) takes action ``k`` at step ``t``: moves to
    the neighbour (a masked move stays and re-enters the cell; turn-limited: is lost), is
    exposed, may be detected and neutralised, or arrives. Returns whether it arrived.

    ``mid`` and ``row``, the episode's map and belief row, are read once per step by the
    caller: read here, after the stores to the state, the compiler cannot keep them in
    registers (measured 17 % more instructions in Monte Carlo runs)."""
    rl, tb, st = rules, tables, state
    c = st.position[b, i]
    st.flight_time[b, i] += 1  # a step flown (a masked move too: time passes in the air)
    if rl.turn_limited:  # 0 = left (+1 step, counter-clockwise), 1 = straight, 2 = right
        d = tb.nb_delta.shape[1]
        k = (st.heading[b, i] + 1 - k + d) % d
    w = tb.nb_code[c]
    nxt = c + tb.nb_delta[w >> PARITY_BIT, k] if (w >> k) & 1 else -1
    patrol = False
    ex = np.inf
    if nxt >= 0:
        patrol, ex = entry_exposure(nxt, t, row, mid, rl.shared, tb, st.belief_occ)
    if ex == np.inf:  # masked move (off the grid or into P(S) = 1): stay, re-enter
        out.invalid_move[b, i] = True
        if rl.turn_limited:  # ... but a fixed-wing UAV cannot hover: it is lost
            pay_step(b, i, rl, out)
            st.active[b, i] = False
            st.crashed[b, i] = True
            scratch.finished[i] = True
            out.terminated[b, i] = True
            out.crashed[b, i] = True
            return False
        nxt = c
        k = st.heading[b, i]
        patrol, ex = entry_exposure(nxt, t, row, mid, rl.shared, tb, st.belief_occ)
    st.position[b, i] = nxt
    st.heading[b, i] = k
    scratch.entered[i] = True
    pay_step(b, i, rl, out)
    st.exposure[b, i] += ex
    det, killed = draw_entry(b, nxt, mid, patrol, rl.lazy, tb, st.truth, rs)
    if det:
        st.detected[b, i] = True
        out.detected[b, i] = True
    if killed:
        st.active[b, i] = False
        st.neutralised[b, i] = True
        scratch.finished[i] = True
        out.terminated[b, i] = True
        out.neutralised[b, i] = True
    elif nxt == rl.target:
        st.active[b, i] = False
        st.arrived[b, i] = True
        scratch.finished[i] = True
        scratch.arrived_now[i] = True
        out.terminated[b, i] = True
        out.arrived[b, i] = True
        return True
    return False


@numba.njit(**NO_NRT, inline="always")
def report_origin_loss(b, i, state, out, scratch):
    """UAV ``i`` of episode ``b`` was lost in the origin at reset: its first step reports it."""
    state.pending[b, i] = False
    scratch.finished[i] = True
    out.terminated[b, i] = True
    if state.crashed[b, i]:
        out.crashed[b, i] = True
    else:
        out.neutralised[b, i] = True


@numba.njit(**NO_NRT, inline="always")
def credit_arrivals(b, prev, new_arrivals, rules, state, out, scratch):
    """The arrival term of the step of episode ``b`` (``new_arrivals`` after ``prev``) by
    ``reward_mode``: a UAV "in the episode" this step is active or finished on this step."""
    rl, st = rules, state
    m = st.position.shape[1]
    if rl.reward_mode == 0:  # individual
        for i in range(m):
            if scratch.arrived_now[i]:
                out.reward[b, i] += rl.w_arrival
                if out.terms:
                    out.arrival[b, i] += rl.w_arrival
    elif rl.reward_mode == 1:  # team
        if new_arrivals > 0:
            for i in range(m):
                if st.active[b, i] or scratch.finished[i]:
                    out.reward[b, i] += rl.w_arrival * new_arrivals
                    if out.terms:
                        out.arrival[b, i] += rl.w_arrival * new_arrivals
    else:  # at_least_k
        if prev < rl.k_arrive <= prev + new_arrivals:
            for i in range(m):
                if st.active[b, i] or scratch.finished[i]:
                    out.reward[b, i] += rl.w_arrival
                    if out.terms:
                        out.arrival[b, i] += rl.w_arrival


@numba.njit(**NO_NRT, inline="always")
def fire_due_events(b, rules, tables, state, out, scratch, rs):
    """Fire the scripted events of episode ``b`` whose trigger holds after this step (its
    step count, or their UAV entering their cell)."""
    tb, st = tables, state
    m = st.position.shape[1]
    for e in range(tb.ev_step.shape[0]):
        if st.fired[b, e]:
            continue
        hit = tb.ev_step[e] >= 0 and st.t[b] == tb.ev_step[e]
        if not hit and tb.ev_cell[e] >= 0:
            u = tb.ev_uav[e]
            hit = u < m and scratch.entered[u] and st.position[b, u] == tb.ev_cell[e]
        if hit:
            st.fired[b, e] = True
            out.report[b] = True
            fire_event(b, e + 1, rules, tb, st, rs)


@numba.njit(**NO_NRT, inline="always")
def lose_in_dead_ends(b, rules, tables, state, out, scratch):
    """Turn-limited: a UAV that entered a dead end (no relative move is legal) is lost now."""
    st = state
    for i in range(st.position.shape[1]):
        if scratch.entered[i] and st.active[b, i]:
            c, h, t = st.position[b, i], st.heading[b, i], st.t[b]
            row, mid = st.belief_row[b], st.map_id[b]
            if dead_end(c, h, t, row, mid, rules.shared, tables, st.belief_occ):
                st.active[b, i] = False
                st.crashed[b, i] = True
                scratch.finished[i] = True
                out.terminated[b, i] = True
                out.crashed[b, i] = True


@numba.njit(**NO_NRT, inline="always")
def end_episode_step(b, rules, state, out):
    """The episode ends when no UAV is active (or pending), or at ``max_cycles`` steps, where
    the active UAVs are truncated (a pending loss is reported as a termination)."""
    st = state
    m = st.position.shape[1]
    any_active = False
    for i in range(m):
        if st.active[b, i] or st.pending[b, i]:
            any_active = True
    if not any_active:
        st.done[b] = True
    elif st.t[b] >= rules.max_cycles:
        for i in range(m):
            if st.active[b, i] or st.pending[b, i]:
                if st.pending[b, i]:
                    st.pending[b, i] = False
                    out.terminated[b, i] = True
                    out.neutralised[b, i] = True
                else:
                    out.truncated[b, i] = True
                st.active[b, i] = False
        st.done[b] = True


@numba.njit(**NO_NRT)
def step_kernel(actions, advance, rules, tables, state, out, scratch, rs):
    """Up to S = ``actions.shape[0]`` steps of every advancing episode, episode by episode.

    ``actions`` (S, 1 or B, m) int64 (one table for every episode, or one each); ``advance``
    (B,) bool, the episodes to step; ``rules``, ``tables``, ``state``: plain tuples of the
    fields of :class:`Rules`, :class:`MapTables` and :class:`EpisodeState`; ``out``: the
    zeroed blocks of :func:`~uavthreat_env.sim_state.new_step_output` (viewed as a
    :class:`StepOutput`), summed and OR-ed over the steps; ``scratch`` (3, m) bool, working
    memory; ``rs`` (4,) uint64, the generator state.

    A step of an episode: every launched active UAV moves (:func:`move_uav`; UAV i waits in
    the origin, its action ignored, while the step count is below ``i * launch_interval``),
    then the arrivals are credited, due events fire, turn-limited UAVs in a dead end are lost
    and the episode may end.
    """
    rl, tb, st = Rules(*rules), MapTables(*tables), EpisodeState(*state)
    o = step_output(out)
    work = StepScratch(scratch[0], scratch[1], scratch[2])
    for b in range(st.position.shape[0]):
        if st.done[b] or not advance[b]:
            continue
        o.stepped[b] = True
        ab = 0 if actions.shape[1] == 1 else b
        for s in range(actions.shape[0]):
            if st.done[b]:
                break
            t, mid, row = st.t[b], st.map_id[b], st.belief_row[b]
            new_arrivals = 0
            for i in range(st.position.shape[1]):
                work.entered[i] = False
                work.finished[i] = False
                work.arrived_now[i] = False
                if not st.active[b, i]:
                    if st.pending[b, i]:  # lost at the origin: report it now
                        report_origin_loss(b, i, st, o, work)
                    continue
                if t < i * rl.launch_interval:  # staggered launch: still waiting in the origin
                    continue
                if move_uav(b, i, actions[s, ab, i], t, mid, row, rl, tb, st, o, work, rs):
                    new_arrivals += 1
            st.t[b] = t + 1
            prev = st.n_arrived[b]
            st.n_arrived[b] = prev + new_arrivals
            credit_arrivals(b, prev, new_arrivals, rl, st, o, work)
            fire_due_events(b, rl, tb, st, o, work, rs)
            if rl.turn_limited:
                lose_in_dead_ends(b, rl, tb, st, o, work)
            end_episode_step(b, rl, st, o)
