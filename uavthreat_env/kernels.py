"""The numba kernels of the batched simulation core (:class:`uavthreat_env.sim.BatchSim`).

One step of B episodes x m UAVs (:func:`step_kernel`) and the reset of some episodes
(:func:`reset_kernel`); the model is described in :mod:`uavthreat_env.sim`. A UAV's entry into a
cell (exposure, lazy presence draw, detection, kill; Eq. 2, 3) is decided by the helpers
:func:`belief_exposure`, :func:`entry_presence` and :func:`entry_detection`, compiled inline
(``inline="always"``) into both kernels; the kernels only draw the uniforms and store the
results. The helpers take and return scalars only: a numba call (inlined or not) that passes
arrays, even just the generator state, costs reference counting per array, more than all the
rest of an agent-step, and keeps LLVM from optimising the kernels' loops (measured: 2-4x
slower steps and resets). (About 600 lines: the two kernels and the helpers they inline are one
unit, read and changed together.)

All inputs are validated in Python (BatchSim) before these are called. Arguments are bundled
into a few stacked arrays (fewer to unbox per call):
``maps`` = (P(E), P(D|E), P(D|~E), P(S|D)) of every map (prior + events), each (K, n) float64,
in one of two forms (the kernels compile once for each): on maps of up to
``sim.MAP_COPY_BYTES`` one writable (4, K, n) array (a copy: fastest, measured ~10 % faster
steps than the other form, whose read-only arrays also cost more to pass); on larger maps a
tuple of four read-only (K, n) arrays, which with one map are views of the scenario's
:class:`~uavthreat_env.risk.RiskMap` fields, never copies (they are the largest tables on a big
map); ``expo_table`` (K, n) likewise: a writable copy, or a read-only view of
``RiskMap.exposure``;
``belief_occ`` (R, n) per-episode belief rows, or a (1, 1) placeholder while beliefs are
shared (the kernels then read the maps and ``expo_table`` only);
``nb_code`` (n,) int32 and ``nb_delta`` (2, D) int64, the neighbour table in compact form
(:func:`encode_neighbors`): bit k of ``nb_code[c]`` says whether direction k stays on the grid,
the bits from :data:`PARITY_BIT` up give the row parity, and the neighbour is
``c + nb_delta[parity, k]``: 4 bytes per cell where an (n, D) int64 table takes 8 D (64 on
square-8, 256 MB on a 2000 x 2000 map);
``ph`` (3, B, m) int64 = (position, heading, flight_time);
``flags`` (6, B, m) bool = (active, pending, arrived, neutralised, detected, crashed);
``ep`` (4, B) int64 = (t, map_id, n_arrived, belief_row);
``ev`` (3, E) int64 = (step, uav, cell) of every scripted event (-1: no such trigger).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from .grid import Grid
from .risk import kill_probability
from .threats import uniform

__all__ = [
    "UNDRAWN",
    "PARITY_BIT",
    "encode_neighbors",
    "decode_neighbors",
    "patrol_at",
    "exposure_of",
    "belief_exposure",
    "entry_presence",
    "entry_detection",
    "dead_end",
    "fire_event",
    "reset_kernel",
    "step_kernel",
]

UNDRAWN = -1  # truth value of a cell whose presence is not drawn yet (lazy mode)
PARITY_BIT = 8  # nb_code[c] >> PARITY_BIT is the row parity of c (bits 0..D-1: valid directions)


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


@numba.njit(cache=True)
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
    P(D|~E), P(S|D). While beliefs are shared and no patrol is there, the kernels read the
    per-map exposure table instead (the same values, computed once). Scalars only: array
    arguments of an inlined helper cost reference counting in the kernels' inner loop."""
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


@numba.njit(cache=True)
def dead_end(
    c,
    h,
    t,
    nb_code,
    nb_delta,
    shared,
    expo_table,
    row,
    belief_occ,
    mid,
    pdt,
    pdc,
    pks,
    patrol_routes,
    patrol_len,
):
    """Turn-limited kinematics: are all three relative moves from cell ``c`` at heading ``h``
    masked at time ``t`` (off the grid or into a cell of belief P(S) = 1)?"""
    d = nb_delta.shape[1]
    w = nb_code[c]
    for a in range(3):
        k = (h + 1 - a + d) % d
        if not (w >> k) & 1:  # off the grid
            continue
        nxt = c + nb_delta[w >> PARITY_BIT, k]
        patrol = patrol_len.shape[0] > 0 and patrol_at(nxt, t, patrol_routes, patrol_len)
        if shared and not patrol:
            if expo_table[row, nxt] < np.inf:
                return False
        else:
            bo = 1.0 if patrol else belief_occ[row, nxt]
            if kill_probability_nb(bo, pdt[mid, nxt], pdc[mid, nxt], pks[mid, nxt]) < 1.0:
                return False
    return True


@numba.njit(cache=True)
def fire_event(b, new_mid, lazy, shared, pocc, map_id, truth, belief_occ, belief_row, rs):
    """Episode ``b`` switches to map ``new_mid``: the truth of the cells whose P(E) changed is
    redrawn from it (lazily: forgotten), and the belief becomes the map."""
    old = map_id[b]
    n = pocc.shape[1]
    for c in range(n):
        if pocc[old, c] != pocc[new_mid, c]:
            if lazy:
                truth[b, c] = UNDRAWN
            else:
                truth[b, c] = 1 if uniform(rs) < pocc[new_mid, c] else 0
    map_id[b] = new_mid
    if shared:
        belief_row[b] = new_mid
    else:
        r = belief_row[b]
        for c in range(n):
            belief_occ[r, c] = pocc[new_mid, c]


@numba.njit(cache=True)
def reset_kernel(
    mask,
    origin,
    lazy,
    shared,
    maps,
    expo_table,
    belief_occ,
    truth,
    patrol_routes,
    patrol_len,
    ev,
    fired,
    ph,
    flags,
    exposure,
    ep,
    done,
    turn_limited,
    h0,
    nb_code,
    nb_delta,
    rs,
):
    """Reset the episodes where ``mask`` (B,) is True; every UAV enters the origin (Eq. 3
    includes it) and may be neutralised there, or lost there under turn-limited kinematics."""
    pocc, pdt, pdc, pks = maps[0], maps[1], maps[2], maps[3]
    position, heading, flight_time = ph[0], ph[1], ph[2]
    active, pending, arrived, neutralised, detected, crashed = (
        flags[0],
        flags[1],
        flags[2],
        flags[3],
        flags[4],
        flags[5],
    )
    t, map_id, n_arrived, belief_row = ep[0], ep[1], ep[2], ep[3]
    ev_step = ev[0]
    B, m = position.shape
    n = pocc.shape[1]
    n_patrol = patrol_len.shape[0]
    for b in range(B):
        if not mask[b]:
            continue
        t[b] = 0
        done[b] = False
        n_arrived[b] = 0
        map_id[b] = 0
        if shared:
            belief_row[b] = 0
        else:
            r = belief_row[b]
            for c in range(n):
                belief_occ[r, c] = pocc[0, c]
        if lazy:
            for c in range(n):
                truth[b, c] = UNDRAWN
        else:
            for c in range(n):
                truth[b, c] = 1 if uniform(rs) < pocc[0, c] else 0
        for e in range(fired.shape[1]):
            fired[b, e] = False
        for e in range(ev_step.shape[0]):
            if ev_step[e] == 0 and not fired[b, e]:
                fired[b, e] = True
                fire_event(b, e + 1, lazy, shared, pocc, map_id, truth, belief_occ, belief_row, rs)
        for i in range(m):
            position[b, i] = origin
            heading[b, i] = h0
            active[b, i] = True
            pending[b, i] = False
            arrived[b, i] = False
            neutralised[b, i] = False
            detected[b, i] = False
            crashed[b, i] = False
            exposure[b, i] = 0.0
            flight_time[b, i] = 0
        mid = map_id[b]
        row = belief_row[b]
        c = origin
        patrol = n_patrol > 0 and patrol_at(c, 0, patrol_routes, patrol_len)
        for i in range(m):  # the origin is entered at reset (Eq. 3 includes it)
            if shared and not patrol:  # one exposure table per map, shared by the episodes
                exposure[b, i] += expo_table[row, c]
            else:
                # shared beliefs pass no belief rows: a patrol cell's P(E) is 1 anyway
                bo = 1.0 if patrol or shared else belief_occ[row, c]
                exposure[b, i] += belief_exposure(patrol, bo, pdt[mid, c], pdc[mid, c], pks[mid, c])
            st = entry_presence(pocc[mid, c], lazy)
            if st < 0:
                st = truth[b, c]
                if st < 0:
                    st = 1 if uniform(rs) < pocc[mid, c] else 0
                    truth[b, c] = st
            pd = entry_detection(st, patrol, pdt[mid, c], pdc[mid, c])
            det = False
            killed = False
            if pd > 0.0:
                u = uniform(rs)
                if u < pd:
                    det = True
                    killed = u < pd * pks[mid, c]
            if det:
                detected[b, i] = True
            if killed:  # neutralised at the origin: reported by the first step
                active[b, i] = False
                pending[b, i] = True
                neutralised[b, i] = True
            if (
                turn_limited
                and active[b, i]
                and dead_end(
                    c,
                    h0,
                    0,
                    nb_code,
                    nb_delta,
                    shared,
                    expo_table,
                    row,
                    belief_occ,
                    mid,
                    pdt,
                    pdc,
                    pks,
                    patrol_routes,
                    patrol_len,
                )
            ):  # no relative move out of the origin: lost at the start (reported by step 1)
                active[b, i] = False
                pending[b, i] = True
                crashed[b, i] = True


@numba.njit(cache=True)
def step_kernel(
    actions,
    advance,
    nb_code,
    nb_delta,
    target,
    max_cycles,
    lazy,
    shared,
    maps,
    expo_table,
    belief_occ,
    truth,
    patrol_routes,
    patrol_len,
    ev,
    fired,
    ph,
    flags,
    exposure,
    ep,
    done,
    reward_mode,
    k_arrive,
    w_arrival,
    step_cost,
    turn_limited,
    launch_interval,
    scratch,
    o_rew,
    o_flags,
    o_ep,
    rs,
):
    """Up to S = ``actions.shape[0]`` steps of every advancing episode, episode by episode.

    ``actions`` (S, 1 or B, m); outputs (zeroed by the caller): ``o_rew`` (1 or 3+, B, m)
    float = (reward[, arrival term, step-cost term, ...]) summed over the steps (with one row
    only the reward is written); ``o_flags`` (7, B, m) = (terminated, truncated,
    arrived, neutralised, detected, invalid_move, crashed) OR-ed over the steps; ``o_ep`` (2, B)
    = (report, stepped). ``reward_mode`` indexes ``REWARD_MODES``; the arrival credit is scaled
    by ``w_arrival`` [reward per credited arrival], ``step_cost`` is paid per step flown.
    ``launch_interval`` [steps]: UAV i waits in the origin (no move, no exposure, no step
    cost, its action ignored) while the episode's step count is below ``i * launch_interval``.
    """
    pocc, pdt, pdc, pks = maps[0], maps[1], maps[2], maps[3]
    position, heading, flight_time = ph[0], ph[1], ph[2]
    active, pending, arrived, neutralised, detected, crashed = (
        flags[0],
        flags[1],
        flags[2],
        flags[3],
        flags[4],
        flags[5],
    )
    t, map_id, n_arrived, belief_row = ep[0], ep[1], ep[2], ep[3]
    ev_step = ev[0]
    ev_uav, ev_cell = ev[1], ev[2]
    # rows of o_rew: the reward, then (when the caller wants the terms) arrival and step cost
    terms = o_rew.shape[0] >= 3
    o_reward = o_rew[0]
    o_arrival = o_rew[1] if terms else o_rew[0]
    o_step = o_rew[2] if terms else o_rew[0]
    o_term, o_trunc, o_arr, o_neut, o_det, o_invalid, o_crash = (
        o_flags[0],
        o_flags[1],
        o_flags[2],
        o_flags[3],
        o_flags[4],
        o_flags[5],
        o_flags[6],
    )
    o_report, o_stepped = o_ep[0], o_ep[1]
    B, m = position.shape
    D = nb_delta.shape[1]
    n_patrol = patrol_len.shape[0]
    S = actions.shape[0]
    entered, finished, arrived_now = scratch[0], scratch[1], scratch[2]
    for b in range(B):
        if done[b] or not advance[b]:
            continue
        o_stepped[b] = True
        ab = 0 if actions.shape[1] == 1 else b  # one action table for every episode, or one each
        for s in range(S):
            if done[b]:
                break
            tb = t[b]
            mid = map_id[b]
            row = belief_row[b]
            new_arrivals = 0
            for i in range(m):
                entered[i] = False
                finished[i] = False
                arrived_now[i] = False
                if not active[b, i]:
                    if pending[b, i]:  # lost at the origin: report it now
                        pending[b, i] = False
                        finished[i] = True
                        o_term[b, i] = True
                        if crashed[b, i]:
                            o_crash[b, i] = True
                        else:
                            o_neut[b, i] = True
                    continue
                if tb < i * launch_interval:  # staggered launch: still waiting in the origin
                    continue
                c = position[b, i]
                k = actions[s, ab, i]
                flight_time[b, i] += 1  # a step flown (a masked move too: time passes in the air)
                if turn_limited:  # 0 = left (+1 step, counter-clockwise), 1 = straight, 2 = right
                    k = (heading[b, i] + 1 - k + D) % D
                w = nb_code[c]
                nxt = c + nb_delta[w >> PARITY_BIT, k] if (w >> k) & 1 else -1
                patrol = False
                ex = np.inf
                if nxt >= 0:
                    patrol = n_patrol > 0 and patrol_at(nxt, tb, patrol_routes, patrol_len)
                    if shared and not patrol:
                        ex = expo_table[row, nxt]
                    else:
                        bo = 1.0 if patrol or shared else belief_occ[row, nxt]
                        ex = belief_exposure(
                            patrol, bo, pdt[mid, nxt], pdc[mid, nxt], pks[mid, nxt]
                        )
                if ex == np.inf:  # masked move (off the grid or into P(S) = 1): stay, re-enter
                    o_invalid[b, i] = True
                    if turn_limited:  # ... but a fixed-wing UAV cannot hover: it is lost
                        o_reward[b, i] -= step_cost
                        if terms:
                            o_step[b, i] -= step_cost
                        active[b, i] = False
                        crashed[b, i] = True
                        finished[i] = True
                        o_term[b, i] = True
                        o_crash[b, i] = True
                        continue
                    nxt = c
                    k = heading[b, i]
                    patrol = n_patrol > 0 and patrol_at(nxt, tb, patrol_routes, patrol_len)
                    if shared and not patrol:
                        ex = expo_table[row, nxt]
                    else:
                        bo = 1.0 if patrol or shared else belief_occ[row, nxt]
                        ex = belief_exposure(
                            patrol, bo, pdt[mid, nxt], pdc[mid, nxt], pks[mid, nxt]
                        )
                position[b, i] = nxt
                heading[b, i] = k
                entered[i] = True
                o_reward[b, i] -= step_cost
                if terms:
                    o_step[b, i] -= step_cost
                exposure[b, i] += ex
                st = entry_presence(pocc[mid, nxt], lazy)
                if st < 0:
                    st = truth[b, nxt]
                    if st < 0:  # the first entry of any UAV of the episode draws it
                        st = 1 if uniform(rs) < pocc[mid, nxt] else 0
                        truth[b, nxt] = st
                pd = entry_detection(st, patrol, pdt[mid, nxt], pdc[mid, nxt])
                det = False
                killed = False
                if pd > 0.0:
                    u = uniform(rs)
                    if u < pd:
                        det = True
                        killed = u < pd * pks[mid, nxt]
                if det:
                    detected[b, i] = True
                    o_det[b, i] = True
                if killed:
                    active[b, i] = False
                    neutralised[b, i] = True
                    finished[i] = True
                    o_term[b, i] = True
                    o_neut[b, i] = True
                elif nxt == target:
                    active[b, i] = False
                    arrived[b, i] = True
                    finished[i] = True
                    arrived_now[i] = True
                    o_term[b, i] = True
                    o_arr[b, i] = True
                    new_arrivals += 1
            t[b] = tb + 1
            prev = n_arrived[b]
            n_arrived[b] = prev + new_arrivals
            # arrival credit: a UAV "in the episode" this step is active or finished on this step
            if reward_mode == 0:  # individual
                for i in range(m):
                    if arrived_now[i]:
                        o_reward[b, i] += w_arrival
                        if terms:
                            o_arrival[b, i] += w_arrival
            elif reward_mode == 1:  # team
                if new_arrivals > 0:
                    for i in range(m):
                        if active[b, i] or finished[i]:
                            o_reward[b, i] += w_arrival * new_arrivals
                            if terms:
                                o_arrival[b, i] += w_arrival * new_arrivals
            else:  # at_least_k
                if prev < k_arrive <= prev + new_arrivals:
                    for i in range(m):
                        if active[b, i] or finished[i]:
                            o_reward[b, i] += w_arrival
                            if terms:
                                o_arrival[b, i] += w_arrival
            # scripted events
            for e in range(ev_step.shape[0]):
                if fired[b, e]:
                    continue
                hit = ev_step[e] >= 0 and t[b] == ev_step[e]
                if not hit and ev_cell[e] >= 0:
                    u = ev_uav[e]
                    hit = u < m and entered[u] and position[b, u] == ev_cell[e]
                if hit:
                    fired[b, e] = True
                    o_report[b] = True
                    fire_event(
                        b, e + 1, lazy, shared, pocc, map_id, truth, belief_occ, belief_row, rs
                    )
            # turn-limited: a UAV that entered a dead end (no relative move is legal) is lost now
            if turn_limited:
                for i in range(m):
                    if entered[i] and active[b, i]:
                        if dead_end(
                            position[b, i],
                            heading[b, i],
                            t[b],
                            nb_code,
                            nb_delta,
                            shared,
                            expo_table,
                            belief_row[b],
                            belief_occ,
                            map_id[b],
                            pdt,
                            pdc,
                            pks,
                            patrol_routes,
                            patrol_len,
                        ):
                            active[b, i] = False
                            crashed[b, i] = True
                            finished[i] = True
                            o_term[b, i] = True
                            o_crash[b, i] = True
            # ending
            any_active = False
            for i in range(m):
                if active[b, i] or pending[b, i]:
                    any_active = True
            if not any_active:
                done[b] = True
            elif t[b] >= max_cycles:
                for i in range(m):
                    if active[b, i] or pending[b, i]:
                        if pending[b, i]:
                            pending[b, i] = False
                            o_term[b, i] = True
                            o_neut[b, i] = True
                        else:
                            o_trunc[b, i] = True
                        active[b, i] = False
                done[b] = True
