"""Compiled min-plus value iteration for the planner-structured networks (forward and backward).

:class:`baselines.networks.planner_vin.PlannerVIN` computes ``V_i <- min_{j in N(i)} (w_j + V_j)``,
``V_target = 0``, for K rounds on an image of learned costs ``w`` (Eq. 8 on the image). Written
as torch operations, each round is a handful of small kernels whose fixed overhead, forward and
backward, dominated imitation training. Here the same rounds run in one numba loop per map:

:func:`value_rounds`    the rounds exactly as the torch code does them, in float32 (the same
                        additions and minima in the same precision, so the values are bit for
                        bit those of the unrolled torch loop), stopping at the fixed point.
:func:`value_fixed_point` the same values by a label-setting search (Dijkstra), which is
                        what the networks call: the fixed point is unique, so the search
                        gives it bit for bit, and it tracks the rounds the sweeps would take.
:func:`value_backward`  the gradient of a fixed point with respect to the costs. At the fixed
                        point every reachable cell's value is ``w_s + V_s`` of its best
                        neighbour ``s`` (the first minimum in the window's row-major order,
                        as max-pooling picks it), so the values form a tree rooted at the
                        target, and ``dV_i / dw_j`` is 1 for each cell j on i's route. The
                        gradient is then one pass over the cells in decreasing value: each
                        cell hands its accumulated gradient to its parent and to the parent's
                        cost. This is the gradient of the unrolled loop wherever the best route
                        is unique; where routes tie it follows torch's rule at the fixed
                        point (square-8: the first minimum, as max-pooling; the cross: shared
                        evenly, as ``amin``), and any such choice is a subgradient of the min.

:func:`greedy_walk` is the walk of :class:`baselines.networks.team_vin.TeamPlannerVIN` that marks
a UAV's cells for the §7 penalties of the next.

:func:`frame_index` finds the distinct maps of a batch of observations (value iteration runs
once per map) and each row's own cell, in one pass.

:class:`MinPlusValue` is the torch autograd function over the fixed point and its gradient. Both kernels take a batch
of maps ``(U, H, W)``; ``eight`` selects the 3x3 window (square-8, the cell itself included, as
the min-pool does; cells off the image are ignored) or the 4-neighbour cross (cells off the
image read ``big``).
"""

from __future__ import annotations

import numba
import numpy as np
import torch
from numpy.typing import NDArray

from planners.kernels import heap_pop, heap_push

__all__ = [
    "value_rounds",
    "value_fixed_point",
    "value_backward",
    "greedy_walk",
    "frame_index",
    "MinPlusValue",
]


@numba.njit(cache=True, inline="always")
def _window_min(cost, v, r, c, H, W, eight, big):
    """min over the window of (cost_j + v_j) at (r, c) and the flat index of the first minimum
    (-1 when nothing in the window is below +inf)."""
    best = np.float32(np.inf)
    arg = -1
    for dr in range(-1, 2):
        rr = r + dr
        for dc in range(-1, 2):
            if not eight and (dr == 0) == (dc == 0):  # the cross: exactly one offset non-zero
                continue
            cc = c + dc
            if rr < 0 or rr >= H or cc < 0 or cc >= W:
                if not eight and big < best:  # the torch cross pads with big
                    best = big
                    arg = -1
                continue
            x = cost[rr, cc] + v[rr, cc]
            if x < best:
                best = x
                arg = rr * W + cc
    return best, arg


@numba.njit(cache=True)
def value_rounds(
    cost: NDArray[np.float32],
    keep: NDArray[np.float32],
    n_rounds: int,
    eight: bool,
    big: float,
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """``(V (U, H, W), rounds (U,))``: up to ``n_rounds`` Jacobi rounds of
    ``V = keep * min(big, min_window(cost + V))`` from ``V = big * keep``; ``rounds[u]`` is the
    number of rounds that changed map u, or -1 if it had not reached its fixed point."""
    U, H, W = cost.shape
    bigf = np.float32(big)
    out = np.empty((U, H, W), dtype=np.float32)
    rounds = np.empty(U, dtype=np.int64)
    for u in range(U):
        v = np.empty((H, W), dtype=np.float32)
        for r in range(H):
            for c in range(W):
                v[r, c] = bigf * keep[u, r, c]
        nv = np.empty_like(v)
        rounds[u] = -1
        for k in range(n_rounds):
            same = True
            for r in range(H):
                for c in range(W):
                    m, _ = _window_min(cost[u], v, r, c, H, W, eight, bigf)
                    if m > bigf:
                        m = bigf
                    m = m * keep[u, r, c]
                    nv[r, c] = m
                    if m != v[r, c]:
                        same = False
            if same:
                rounds[u] = k
                break
            v, nv = nv, v
        out[u] = v
    return out, rounds


# The signature of value_rounds on purpose: a drop-in for it (value_backward's is alike in
# shape only).
@numba.njit(cache=True)
def value_fixed_point(
    cost: NDArray[np.float32],
    keep: NDArray[np.float32],
    n_rounds: int,
    eight: bool,
    big: float,
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """:func:`value_rounds` by a label-setting search (Dijkstra) where that gives the same
    result, which is far fewer operations than K sweeps of the image.

    With costs > 0 the rounds' fixed point is unique, and a cell i's value is
    ``fl(w_j + V_j)`` of its best neighbour j, which a search settles before i: the search
    computes the same float32 sums and minima, so the same values bit for bit. The rounds reach
    the fixed point after ``h = max_i h_i`` rounds, h_i being the fewest moves of an optimal
    route from cell i (tracked by the search), and detect it one round later. A map with
    ``h >= n_rounds`` (not at its fixed point, or not seen to be, after K rounds), a map with a
    cost <= 0 (or one that float32 loses next to a value) and a target mask other than 0/1 are
    left to :func:`value_rounds`.
    """
    U, H, W = cost.shape
    n = H * W
    bigf = np.float32(big)
    out = np.empty((U, H, W), dtype=np.float32)
    rounds = np.empty(U, dtype=np.int64)
    hkey = np.empty(n, dtype=np.float32)  # the planners' indexed heap: one entry per cell
    hnode = np.empty(n, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    for u in range(U):
        c_u = cost[u].ravel()
        k_u = keep[u].ravel()
        simple = True  # costs > 0 and a 0/1 target mask: the search applies
        for i in range(n):
            if not c_u[i] > 0.0 or (k_u[i] != 0.0 and k_u[i] != 1.0):
                simple = False
                break
        if not simple:
            v1, r1 = value_rounds(cost[u : u + 1], keep[u : u + 1], n_rounds, eight, big)
            out[u] = v1[0]
            rounds[u] = r1[0]
            continue
        v = np.full(n, bigf, dtype=np.float32)
        hops = np.zeros(n, dtype=np.int64)
        done = np.zeros(n, dtype=np.bool_)
        pos[:] = -1
        m = 0
        for i in range(n):
            if k_u[i] == 0.0:  # the targets: V = 0 (keep multiplies every value by 0)
                v[i] = np.float32(0.0)
                m = heap_push(hkey, hnode, pos, m, i, v[i])
        worst = 0
        while m > 0:
            j, m = heap_pop(hkey, hnode, pos, m)
            done[j] = True
            if hops[j] > worst:
                worst = hops[j]
            offer = c_u[j] + v[j]  # what j offers every cell of whose window it is part
            if not offer < bigf:
                continue
            if not offer > v[j]:  # a cost below float32's resolution at this value
                worst = n_rounds  # the search's order argument fails: use the rounds
                break
            r, c = j // W, j % W
            for dr in range(-1, 2):
                rr = r + dr
                if rr < 0 or rr >= H:
                    continue
                for dc in range(-1, 2):
                    if (dr == 0 and dc == 0) or (not eight and dr != 0 and dc != 0):
                        continue
                    cc = c + dc
                    if cc < 0 or cc >= W:
                        continue
                    i = rr * W + cc
                    if done[i] or k_u[i] == 0.0:
                        continue
                    if offer < v[i]:
                        v[i] = offer
                        hops[i] = hops[j] + 1
                        m = heap_push(hkey, hnode, pos, m, i, offer)  # or lower its key
                    elif offer == v[i] and hops[j] + 1 < hops[i]:
                        hops[i] = hops[j] + 1
        if worst >= n_rounds:  # the rounds stop short of the fixed point, or do not see it
            v1, r1 = value_rounds(cost[u : u + 1], keep[u : u + 1], n_rounds, eight, big)
            out[u] = v1[0]
            rounds[u] = r1[0]
            continue
        for i in range(n):
            out[u, i // W, i % W] = v[i]
        rounds[u] = worst
    return out, rounds


# A kernel's typed arrays: alike in shape to heading_vin.heading_value_backward's and
# uavthreat_env.sim_evidence.fuse_losses' signatures only (other states, other kernels).
@numba.njit(cache=True)
def value_backward(
    cost: NDArray[np.float32],
    v: NDArray[np.float32],
    keep: NDArray[np.float32],
    grad_v: NDArray[np.float32],
    eight: bool,
    big: float,
) -> NDArray[np.float32]:
    """(U, H, W) gradient with respect to ``cost`` of a fixed point ``v`` of
    :func:`value_rounds`, given the gradient ``grad_v`` of the loss with respect to ``v``."""
    U, H, W = cost.shape
    bigf = np.float32(big)
    grad_c = np.zeros((U, H, W), dtype=np.float32)
    for u in range(U):
        flat_v = v[u].ravel()
        total = grad_v[u].ravel().astype(np.float64)
        gc = np.zeros(H * W, dtype=np.float64)
        order = np.argsort(-flat_v, kind="mergesort")  # parents have strictly lower values
        for i in order:
            r, c = i // W, i % W
            if keep[u, r, c] == 0.0 or flat_v[i] >= bigf or total[i] == 0.0:
                continue  # the target, an unreachable cell, or nothing to pass on
            best, j = _window_min(cost[u], v[u], r, c, H, W, eight, bigf)
            if j < 0 or j == i:
                continue
            if eight:  # max-pooling routes the gradient to the first minimum
                gc[j] += total[i]
                total[j] += total[i]
                continue
            # the cross is torch's amin, which shares the gradient evenly among tied minima
            ties = 0
            for rr, cc in ((r, c + 1), (r + 1, c), (r, c - 1), (r - 1, c)):
                if 0 <= rr < H and 0 <= cc < W and cost[u, rr, cc] + v[u, rr, cc] == best:
                    ties += 1
            share = total[i] / ties
            for rr, cc in ((r, c + 1), (r + 1, c), (r, c - 1), (r - 1, c)):
                if 0 <= rr < H and 0 <= cc < W and cost[u, rr, cc] + v[u, rr, cc] == best:
                    gc[rr * W + cc] += share
                    total[rr * W + cc] += share
        for i in range(H * W):
            grad_c[u, i // W, i % W] = gc[i]
    return grad_c


@numba.njit(cache=True)
def greedy_walk(
    wv: NDArray[np.float32],
    nb: NDArray[np.int64],
    origin: int,
    target: NDArray[np.int64],
    max_moves: int,
) -> NDArray[np.float32]:
    """(U, n) 0/1 cells of the greedy walk from ``origin`` to ``target[u]`` on ``wv`` (U, n + 1)
    (slot n: off the grid), moving to the neighbour (``nb`` (n, D), n off the grid) of least
    ``wv``, the first in direction order among ties; origin and target excluded."""
    U, n1 = wv.shape
    cells = np.zeros((U, n1 - 1), dtype=np.float32)
    for u in range(U):
        x = origin
        for _ in range(max_moves):
            if x == target[u]:
                break
            best = np.inf
            nxt = x
            for d in range(nb.shape[1]):
                j = nb[x, d]
                if wv[u, j] < best:
                    best = wv[u, j]
                    nxt = j
            x = nxt
            if x != target[u] and x < n1 - 1:
                cells[u, x] = 1.0
    return cells


@numba.njit(cache=True, inline="always")
def _same_frame(x, n, m, channels):
    """Whether rows n and m of x (N, C, P) agree exactly on ``channels``."""
    for a in range(len(channels)):
        ra, rb = x[n, channels[a]], x[m, channels[a]]
        for p in range(len(ra)):
            if ra[p] != rb[p]:
                return False
    return True


@numba.njit(cache=True, inline="always")
def _own_cell(row, n, cell, hit):
    """The first non-zero pixel of ``row`` and its value into cell[n], hit[n]."""
    for p in range(len(row)):
        if row[p] != 0.0:
            cell[n] = p
            hit[n] = row[p]
            return


@numba.njit(cache=True)
def frame_index(
    obs: NDArray[np.float32], channels: NDArray[np.int64], own: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float32]]:
    """``(rep (U,), inv (N,), cell (N,), hit (N,))`` of a batch of image observations
    ``obs`` (N, C, H, W): the rows ``rep`` hold the U distinct frames of ``channels`` (the map:
    belief and target), ``inv[n]`` is row n's frame, ``cell[n]`` the first pixel of channel
    ``own`` that is not 0 (the UAV's cell; 0 if none) and ``hit[n]`` its value. Frames are
    compared exactly, after a hash that finds the candidates."""
    N = obs.shape[0]
    n_pix = obs.shape[2] * obs.shape[3]
    x = obs.reshape(N, obs.shape[1], n_pix)
    n_ch = len(channels)
    weights = np.empty((n_ch, n_pix), dtype=np.float64)  # fixed weights of the hash
    k = 0
    for a in range(n_ch):
        for p in range(n_pix):
            k += 1
            weights[a, p] = ((k * 2654435761) % 4294967296) / 4294967296.0 + 0.5
    keys = np.empty(N, dtype=np.float64)
    rep = np.empty(N, dtype=np.int64)
    inv = np.empty(N, dtype=np.int64)
    cell = np.zeros(N, dtype=np.int64)
    hit = np.zeros(N, dtype=np.float32)
    U = 0
    for n in range(N):
        if n > 0 and _same_frame(x, n, n - 1, channels):  # batches come map by map
            inv[n] = inv[n - 1]
            keys[n] = keys[n - 1]
            _own_cell(x[n, own], n, cell, hit)
            continue
        h = 0.0
        for a in range(n_ch):
            row = x[n, channels[a]]
            wa = weights[a]
            for p in range(n_pix):
                h += row[p] * wa[p]
        keys[n] = h
        found = -1
        for u in range(U - 1, -1, -1):  # the latest frames first: batches come map by map
            if keys[rep[u]] != h:
                continue
            if _same_frame(x, n, rep[u], channels):
                found = u
                break
        if found < 0:
            rep[U] = n
            found = U
            U += 1
        inv[n] = found
        _own_cell(x[n, own], n, cell, hit)
    return rep[:U].copy(), inv, cell, hit


class MinPlusValue(torch.autograd.Function):
    """``V = MinPlusValue.apply(cost, keep, v, eight, big)``: the fixed point ``v`` (computed by
    :func:`value_rounds`, passed in) as a function of ``cost`` (U, H, W) for autograd."""

    @staticmethod
    def forward(ctx, cost, keep, v, eight, big):  # noqa: D102
        ctx.save_for_backward(cost, keep, v)
        ctx.eight, ctx.big = bool(eight), float(big)
        return v.clone()

    @staticmethod
    def backward(ctx, grad_v):  # noqa: D102
        cost, keep, v = ctx.saved_tensors
        g = value_backward(
            cost.detach().contiguous().numpy(),
            v.contiguous().numpy(),
            keep.contiguous().numpy(),
            grad_v.detach().to(torch.float32).contiguous().numpy(),
            ctx.eight,
            ctx.big,
        )
        return torch.from_numpy(g), None, None, None, None
