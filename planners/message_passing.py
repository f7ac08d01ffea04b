"""The compiled core of :mod:`planners.distributed`: nodes that exchange labels by messages.

An event-driven simulation of the asynchronous distributed Bellman-Ford of paper §5.2 (the
model is in :mod:`planners.distributed`): a heap of message arrival, wake-up and change times
(:class:`Events`), the nodes' labels and what they last received (:class:`Nodes`), the links
and the schedule of changes, compiled with numba. :func:`run_simulation` runs it to the end;
the public API, its checks and its result are
:func:`planners.distributed.simulate_async_bellman_ford`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["Links", "Nodes", "Outcome", "Schedule", "Timing", "Trace", "run_simulation"]

# Event kinds, in the order they are handled at equal times.
_EV_CHANGE, _EV_MESSAGE, _EV_WAKE = 0, 1, 2
# Status codes of the kernel.
_DONE, _FULL, _MAX_EVENTS = 0, 1, 2
# Indices into the int64 counters array.
_C_MESSAGES, _C_UPDATES, _C_EVENTS, _C_ORDER, _C_SIZE, _C_PHASE, _C_SAMPLES = range(7)
_C_MSG_AFTER, _C_UPD_AFTER = 7, 8
# Indices into the float64 clock array.
_T_NOW, _T_NEXT_SAMPLE, _T_LAST_LABEL_CHANGE, _T_LAST_CHANGE, _T_DT = range(5)


# --------------------------------------------------------------------------- kernel state
class Events(NamedTuple):
    """The event heap, ordered by (time, kind, creation order) over ``[:cnt[_C_SIZE]]``."""

    t: NDArray[np.float64]  # (cap,) [simulated time] when it happens
    kind: NDArray[np.int64]  # (cap,) _EV_CHANGE, _EV_MESSAGE or _EV_WAKE
    node: NDArray[np.int64]  # (cap,) [cell] the node it happens at (a change: its index)
    slot: NDArray[np.int64]  # (cap,) a message: the sender's slot in the receiver's table
    val: NDArray[np.float64]  # (cap,) [cost] a message: the label sent
    seq: NDArray[np.int64]  # (cap,) a message: the sender's sequence number
    order: NDArray[np.int64]  # (cap,) creation order, which breaks ties (deterministic)


class Nodes(NamedTuple):
    """What every node knows: its label and the last label received from each neighbour."""

    D: NDArray[np.float64]  # (n,) [cost] D_i
    Dhat: NDArray[np.float64]  # (n, degree) [cost] D_ij, the last label received from j
    seen: NDArray[np.int64]  # (n, degree) the sequence number of that label
    sent: NDArray[np.int64]  # (n,) labels sent (the sequence number of the last one)
    pending: NDArray[np.bool_]  # (n,) a wake-up is queued


class Links(NamedTuple):
    """The grid's links: ``d_ij = w[j]`` into each neighbour ``j = nbr[i, k]``."""

    w: NDArray[np.float64]  # (n,) [cost] link weights in force (changed by the schedule)
    nbr: NDArray[np.int64]  # (n, degree) [cell] neighbours, -1 off the grid
    rev: NDArray[np.int64]  # (n, degree) the slot of i in the table of nbr[i, k]
    target: int  # [cell] D_T = 0


class Schedule(NamedTuple):
    """The map changes: change ``k`` sets ``w[cells[ptr[k]:ptr[k + 1]]]`` to the same slice of
    ``w``; ``ref[k]`` are the cold labels of phase ``k`` (before change ``k``; the last after
    every change)."""

    ptr: NDArray[np.int64]  # (changes + 1,)
    cells: NDArray[np.int64]  # (m,) [cell]
    w: NDArray[np.float64]  # (m,) [cost]
    ref: NDArray[np.float64]  # (changes + 1, n) [cost] D* of each phase


class Trace(NamedTuple):
    """The convergence samples (:func:`_sample`)."""

    t: NDArray[np.float64]  # (s,) [simulated time]
    err: NDArray[np.float64]  # (s,) [cost] max |D - D*| where both are finite
    wrong: NDArray[np.int64]  # (s,) [nodes] whose label is not D*


class Timing(NamedTuple):
    """The run's random delays and bounds."""

    d_lo: float  # [simulated time] message delays are uniform in [d_lo, d_hi]
    d_hi: float  # [simulated time]
    wake_hi: float  # [simulated time] a node wakes uniformly in [0, wake_hi] after an input
    rtol: float  # relative tolerance of a "wrong" label in the trace
    max_events: int  # [events] the run gives up after this many


# --------------------------------------------------------------------------- kernels
@numba.njit(cache=True)
def _ev_less(ev, a, b):
    if ev.t[a] != ev.t[b]:
        return ev.t[a] < ev.t[b]
    if ev.kind[a] != ev.kind[b]:
        return ev.kind[a] < ev.kind[b]
    return ev.order[a] < ev.order[b]


@numba.njit(cache=True)
def _ev_swap(ev, a, b):
    ev.t[a], ev.t[b] = ev.t[b], ev.t[a]
    ev.kind[a], ev.kind[b] = ev.kind[b], ev.kind[a]
    ev.node[a], ev.node[b] = ev.node[b], ev.node[a]
    ev.slot[a], ev.slot[b] = ev.slot[b], ev.slot[a]
    ev.val[a], ev.val[b] = ev.val[b], ev.val[a]
    ev.seq[a], ev.seq[b] = ev.seq[b], ev.seq[a]
    ev.order[a], ev.order[b] = ev.order[b], ev.order[a]


@numba.njit(cache=True)
def _ev_push(ev, cnt, t, kind, node, slot, val, seq):
    i = cnt[_C_SIZE]
    cnt[_C_SIZE] = i + 1
    ev.t[i] = t
    ev.kind[i] = kind
    ev.node[i] = node
    ev.slot[i] = slot
    ev.val[i] = val
    ev.seq[i] = seq
    ev.order[i] = cnt[_C_ORDER]  # ties broken by creation order: deterministic
    cnt[_C_ORDER] += 1
    while i > 0:
        p = (i - 1) >> 1
        if _ev_less(ev, i, p):
            _ev_swap(ev, i, p)
            i = p
        else:
            break


@numba.njit(cache=True)
def _ev_pop(ev, cnt):
    """Move the earliest event to the end of the heap's used part; return its index."""
    last = cnt[_C_SIZE] - 1
    _ev_swap(ev, 0, last)
    cnt[_C_SIZE] = last
    i = 0
    while True:
        child = 2 * i + 1
        if child >= last:
            break
        if child + 1 < last and _ev_less(ev, child + 1, child):
            child += 1
        if _ev_less(ev, child, i):
            _ev_swap(ev, i, child)
            i = child
        else:
            break
    return last


@numba.njit(cache=True)
def _sample(D, ref, phase, clock, cnt, trace, rtol):
    """Record ``max |D - D*|`` and the number of wrong labels at the next sample time.

    When the trace is full, every other sample is dropped and the spacing doubles, so a long
    run keeps a trace of bounded size over its whole duration.
    """
    tr_t, tr_err, tr_wrong = trace
    k = cnt[_C_SAMPLES]
    if k >= tr_t.shape[0]:
        half = tr_t.shape[0] // 2
        for q in range(half):
            tr_t[q] = tr_t[2 * q]
            tr_err[q] = tr_err[2 * q]
            tr_wrong[q] = tr_wrong[2 * q]
        k = half
        clock[_T_DT] *= 2.0
    err = 0.0
    wrong = 0
    for i in range(D.shape[0]):
        a = D[i]
        b = ref[phase, i]
        if a == b:
            continue
        if math.isinf(a) or math.isinf(b):
            wrong += 1
            continue
        e = abs(a - b)
        if e > err:
            err = e
        if e > rtol * max(1.0, abs(b)):
            wrong += 1
    tr_t[k] = clock[_T_NEXT_SAMPLE]
    tr_err[k] = err
    tr_wrong[k] = wrong
    cnt[_C_SAMPLES] = k + 1


@numba.njit(cache=True)
def _run(rng, nodes, links, ev, sched, cnt, clock, timing, trace):
    """Process events until none is left (_DONE), the heap may overflow (_FULL), or
    ``timing.max_events`` (_MAX_EVENTS)."""
    D, Dhat, seen, sent, pending = nodes
    w, nbr, rev, target = links
    wake_hi = timing.wake_hi
    degree = nbr.shape[1]
    n = D.shape[0]
    n_changes = sched.ptr.shape[0] - 1
    while cnt[_C_SIZE] > 0:
        # Room for the worst event: a change wakes at most n nodes (one pending wake-up per
        # node), a wake-up sends at most `degree` messages.
        if cnt[_C_SIZE] + n + degree + 2 > ev.t.shape[0]:
            return _FULL
        if cnt[_C_EVENTS] >= timing.max_events:
            return _MAX_EVENTS
        t = ev.t[0]
        while clock[_T_NEXT_SAMPLE] < t:
            _sample(D, sched.ref, cnt[_C_PHASE], clock, cnt, trace, timing.rtol)
            clock[_T_NEXT_SAMPLE] += clock[_T_DT]
        e = _ev_pop(ev, cnt)
        cnt[_C_EVENTS] += 1
        clock[_T_NOW] = t
        kind = ev.kind[e]
        i = ev.node[e]
        if kind == _EV_CHANGE:
            # Node-local knowledge of link weights: the neighbours of a changed cell j learn
            # the new weight of their link into j, and wake up.
            cnt[_C_PHASE] = i + 1
            clock[_T_LAST_CHANGE] = t
            cnt[_C_MSG_AFTER] = 0
            cnt[_C_UPD_AFTER] = 0
            for q in range(sched.ptr[i], sched.ptr[i + 1]):
                j = sched.cells[q]
                w[j] = sched.w[q]
                for k in range(degree):
                    u = nbr[j, k]
                    if u >= 0 and not pending[u]:
                        pending[u] = True
                        wake = t + rng.uniform(0.0, wake_hi)
                        _ev_push(ev, cnt, wake, _EV_WAKE, u, 0, 0.0, 0)
        elif kind == _EV_MESSAGE:
            k = ev.slot[e]
            if ev.seq[e] > seen[i, k]:  # out-of-order delivery: keep the newest label only
                seen[i, k] = ev.seq[e]
                Dhat[i, k] = ev.val[e]
                if not pending[i]:
                    pending[i] = True
                    _ev_push(ev, cnt, t + rng.uniform(0.0, wake_hi), _EV_WAKE, i, 0, 0.0, 0)
        else:
            pending[i] = False
            cnt[_C_UPDATES] += 1
            cnt[_C_UPD_AFTER] += 1
            if i == target:
                new = 0.0
            else:
                new = np.inf
                for k in range(degree):
                    j = nbr[i, k]
                    if j >= 0:
                        cand = w[j] + Dhat[i, k]  # Eq. 8 with the last label received from j
                        if cand < new:
                            new = cand
            if new != D[i]:
                D[i] = new
                clock[_T_LAST_LABEL_CHANGE] = t
                sent[i] += 1
                for k in range(degree):
                    j = nbr[i, k]
                    if j >= 0:
                        cnt[_C_MESSAGES] += 1
                        cnt[_C_MSG_AFTER] += 1
                        arrive = t + rng.uniform(timing.d_lo, timing.d_hi)
                        _ev_push(ev, cnt, arrive, _EV_MESSAGE, j, rev[i, k], new, sent[i])
    # a final sample at the end, so the trace shows the converged state
    _sample(D, sched.ref, min(cnt[_C_PHASE], n_changes), clock, cnt, trace, timing.rtol)
    return _DONE


class Outcome(NamedTuple):
    """What a finished run counted (:func:`run_simulation`)."""

    messages: int  # messages sent in the whole run
    updates: int  # label computations (node wake-ups) in the whole run
    messages_after_last_change: int
    updates_after_last_change: int
    last_label_change: float  # [simulated time] of the last label change
    samples: int  # entries of the trace


def run_simulation(rng, nodes, links, sched, times, sample_dt, timing, trace) -> Outcome | None:
    """Queue the changes at ``times`` and the target's first wake-up, then run the events to
    the end, growing the event heap whenever it may overflow; samples every ``sample_dt``
    into ``trace``. Returns None past ``timing.max_events`` events."""
    cnt = np.zeros(9, dtype=np.int64)
    clock = np.zeros(5)
    clock[_T_DT] = sample_dt
    cap = max(1024, 4 * nodes.D.shape[0])
    i64 = np.int64
    ev = Events(
        np.empty(cap), np.empty(cap, dtype=i64), np.empty(cap, dtype=i64),
        np.empty(cap, dtype=i64), np.empty(cap), np.empty(cap, dtype=i64),
        np.empty(cap, dtype=i64),
    )  # fmt: skip
    for k, t in enumerate(times):
        _ev_push(ev, cnt, t, _EV_CHANGE, k, 0, 0.0, 0)
    # The target knows D_T = 0 at time 0 and tells its neighbours.
    nodes.pending[links.target] = True
    _ev_push(ev, cnt, 0.0, _EV_WAKE, links.target, 0, 0.0, 0)
    while True:
        status = _run(rng, nodes, links, ev, sched, cnt, clock, timing, trace)
        if status == _DONE:
            break
        if status == _MAX_EVENTS:
            return None
        size = int(cnt[_C_SIZE])
        grown = []
        for a in ev:
            b = np.empty(2 * a.shape[0], dtype=a.dtype)
            b[:size] = a[:size]
            grown.append(b)
        ev = Events(*grown)
    after = bool(times)  # without changes, "after the last change" is the whole run
    return Outcome(
        int(cnt[_C_MESSAGES]),
        int(cnt[_C_UPDATES]),
        int(cnt[_C_MSG_AFTER]) if after else int(cnt[_C_MESSAGES]),
        int(cnt[_C_UPD_AFTER]) if after else int(cnt[_C_UPDATES]),
        float(clock[_T_LAST_LABEL_CHANGE]),
        int(cnt[_C_SAMPLES]),
    )
