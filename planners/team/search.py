"""Compiled inner loops of the team strategies on one map (§7 sweep, §9 local search).

A penalty sweep plans m vehicles for each of many penalties and scores every team by the
exact P(at least k arrive); the local search of ``optimize`` plans the paths that avoid the
other vehicles' cells under each penalty and scores each candidate team. On a small map the
900-cell labelling is a few microseconds; what costs is the Python around it (a ``Path`` per
plan, the checks and the numpy reduction of an exact evaluation per team). These kernels run
the loops compiled and return cells and scores only, so the strategies build ``Path`` objects
for the teams they return and no others.

One implementation: every plan is :func:`planners.buckets.plan_cells`, the bucket-queue search
(labels, successors, tie-breaks) of ``plan_path``'s Bellman-Ford, and every score is
:func:`uavthreat_env.exact.team_outcome`, the DP of :func:`uavthreat_env.exact.exact_outcome`
on the per-cell tables of :func:`uavthreat_env.exact.entry_survival`. The results are those
of the public calls bit for bit; a kernel that meets a case outside its reach (a search that
needs the sweeps' fallback, an unreachable target, a path entering a cell twice, too many
joint states) returns a non-zero status and the caller redoes that step with the public
calls, which also raise their usual errors.

Plans not made. The sweep and the avoiding candidates plan on ``w`` plus a penalty ``pen``
on fixed cells, for many ``pen``. Once the plan at some ``pen`` enters none of the penalised
cells and no tie could turn it elsewhere (:func:`planners.buckets.stable_chain`), the plan
at any larger penalty is that same path (the weights only rise, and not on it), as long as
that search would finish (:func:`planners.buckets.settles_once`): then it is copied, not
searched. In a sweep, a vehicle is copied when the vehicles before it are those of the team
it copies from, and a team equal to the one before gets its score. ``optimize`` also hands
``avoiding_paths`` the plans the sweep already made on the same weights.

Teams and candidate lists are ragged: the cells of path ``j`` are ``flat[bounds[j]:bounds[j + 1]]``.

numba's on-disk cache is checked against this file only: after changing the search of
:mod:`planners.buckets` or the DP of :mod:`uavthreat_env.exact`, delete the cached kernels
(``planners/team/__pycache__/search.*.nb*``) so they are compiled again with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import accumulate

import numba
import numpy as np
from numpy.typing import NDArray

from uavthreat_env.exact import at_least, team_outcome

from ..buckets import NO_PATH, plan_cells, settles_once, stable_chain

__all__ = [
    "sweep_teams",
    "avoiding_paths",
    "greedy_replace",
    "join_paths",
    "split_paths",
    "OK",
    "NO_PATH",
]

#: Status of a kernel that finished.
OK = 0
# Status offset of a team the exact kernel declined (1: a cell entered twice, 2: too many states).
_SCORE = 10


def join_paths(cells: Sequence[NDArray[np.int64]]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Paths (int64 cell arrays) as the ragged ``(flat, bounds)`` of the kernels."""
    bounds = np.fromiter(accumulate((c.size for c in cells), initial=0), np.int64, len(cells) + 1)
    return np.concatenate(cells).astype(np.int64, copy=False), bounds


def split_paths(flat: NDArray[np.int64], bounds: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """The paths of a ragged ``(flat, bounds)`` (views of ``flat``)."""
    b = bounds.tolist()
    return [flat[b[j] : b[j + 1]] for j in range(len(b) - 1)]


@numba.njit(cache=True)
def _append(flat, top, cells, length):
    """``flat`` with ``cells[:length]`` written at ``top`` (grown if full)."""
    if top + length > flat.size:
        grown = np.empty(max(2 * flat.size, top + length), dtype=np.int64)
        grown[:top] = flat[:top]
        flat = grown
    flat[top : top + length] = cells[:length]
    return flat


@numba.njit(cache=True)
def _score(flat, bounds, lo, m, tables, max_states, k, out):
    """``(status, P(at least k))`` of the team of paths ``lo .. lo + m - 1``."""
    a = bounds[lo]
    local = bounds[lo : lo + m + 1] - a
    st = team_outcome(
        flat[a : bounds[lo + m]], local, tables[0], tables[1], tables[2], max_states, out
    )
    if st != 0:
        return _SCORE + st, 0.0
    return OK, at_least(out, k)


@numba.njit(cache=True)
def _free_of(cells, length, penalty):
    """No cell the path ``cells[:length]`` enters is penalised."""
    for j in range(1, length):
        if penalty[cells[j]] != 0.0:
            return False
    return True


@numba.njit(cache=True)
def _same_paths(flat, bounds, a, b, count):
    """Paths ``a .. a + count - 1`` of ``flat`` are paths ``b .. b + count - 1``."""
    for j in range(count):
        if not _same(
            flat, bounds[a + j], bounds[a + j + 1], flat, bounds[b + j], bounds[b + j + 1]
        ):
            return False
    return True


@numba.njit(cache=True)
def sweep_teams(
    w, grid_args, target, origin, m, pens, first, tables, max_states, k
):  # pragma: no cover
    """The §7 teams of every penalty and their scores (:meth:`TargetPlanner.plan_team` loop).

    For each ``pens[i]``: vehicle 1 is ``first``; vehicle u + 1 is planned on ``w`` plus
    ``pens[i]`` on each inner cell of vehicles 1..u (accumulating), as ``plan_team`` does.
    ``grid_args`` is :meth:`BucketSolver.kernel_args`, ``tables`` :func:`entry_survival`.
    Returns ``(status, flat, bounds, scores)``: team i is paths ``i m .. i m + m - 1`` and
    ``scores[i]`` its ``p_at_least(risk, team, k)``. A vehicle whose plan at a smaller
    penalty, after the same earlier vehicles, is known to hold for this one is copied (see
    the module docstring), and a team equal to the one before gets its score.
    """
    n = grid_args[0] * grid_args[1]
    n_pens = pens.size
    dist = np.empty(n)
    succ = np.empty(n, dtype=np.int32)
    buf = np.empty(n, dtype=np.int64)
    extra = np.empty(n)
    wp = np.empty(n)
    flat = np.empty(max(64, 2 * n_pens * m * first.size), dtype=np.int64)
    bounds = np.zeros(n_pens * m + 1, dtype=np.int64)
    scores = np.empty(n_pens)
    out = np.empty(m + 1)
    top = 0
    # held[u]: a team whose vehicle u holds for larger penalties after its vehicles 1..u - 1
    held = np.full(m, -1, dtype=np.int64)
    for i in range(n_pens):
        pen = pens[i]
        extra[:] = 0.0
        penalised = False  # extra has a non-zero entry (else the weights are the plain ones)
        for u in range(m):
            if not penalised:  # plain weights: vehicle 1's path (plan_team's memo)
                flat = _append(flat, top, first, first.size)
                length = first.size
            else:
                for j in range(n):
                    wp[j] = w[j] + extra[j]
                h = held[u]
                if (
                    h >= 0
                    and pen >= pens[h]
                    and _same_paths(flat, bounds, i * m, h * m, u)
                    and settles_once(wp, grid_args)
                ):
                    a = bounds[h * m + u]
                    length = bounds[h * m + u + 1] - a
                    flat = _append(flat, top, flat[a : a + length], length)
                else:
                    st, length = plan_cells(wp, grid_args, target, origin, dist, succ, buf)
                    if st != OK:
                        return st, flat[:top], bounds, scores
                    if (
                        (h < 0 or pen < pens[h])
                        and _free_of(buf, length, extra)
                        and stable_chain(wp, grid_args, dist, buf, length)
                    ):
                        held[u] = i
                    flat = _append(flat, top, buf, length)
            for j in range(top + 1, top + length - 1):
                extra[flat[j]] += pen
            if pen != 0.0 and length > 2:
                penalised = True
            top += length
            bounds[i * m + u + 1] = top
        if i > 0 and _same_paths(flat, bounds, i * m, (i - 1) * m, m):
            scores[i] = scores[i - 1]
            continue
        st, s = _score(flat, bounds, i * m, m, tables, max_states, k, out)
        if st != OK:
            return st, flat[:top], bounds, scores
        scores[i] = s
    return OK, flat[:top], bounds, scores


@numba.njit(cache=True)
def avoiding_paths(
    w, grid_args, target, origin, used, pens, known, known_flat, known_bounds
):  # pragma: no cover
    """The safest path on ``w + pen * used`` for each ``pen > 0`` of ``pens``, in order.

    Penalties that leave the target unreachable are skipped (``plan`` raises
    ``NoPathError`` for them). Where ``known[i]``, the path of ``pens[i]`` is given (path i of
    ``known_flat, known_bounds``, planned elsewhere on the same weights); a plan known to hold
    from a smaller penalty is copied (see the module docstring). Returns
    ``(status, flat, bounds)``.
    """
    n = grid_args[0] * grid_args[1]
    dist = np.empty(n)
    succ = np.empty(n, dtype=np.int32)
    buf = np.empty(n, dtype=np.int64)
    wp = np.empty(n)
    flat = np.empty(64, dtype=np.int64)
    bounds = np.zeros(pens.size + 1, dtype=np.int64)
    count = 0
    top = 0
    held = -1  # the plan (its index in the output) that holds for penalties >= held_pen
    held_pen = np.inf
    for i in range(pens.size):
        pen = pens[i]
        if pen <= 0.0:
            continue
        if known[i]:
            a = known_bounds[i]
            length = known_bounds[i + 1] - a
            flat = _append(flat, top, known_flat[a : a + length], length)
            top += length
            count += 1
            bounds[count] = top
            continue
        for j in range(n):
            wp[j] = w[j] + pen * used[j]
        if pen >= held_pen and settles_once(wp, grid_args):
            a = bounds[held]
            length = bounds[held + 1] - a
            flat = _append(flat, top, flat[a : a + length], length)
        else:
            st, length = plan_cells(wp, grid_args, target, origin, dist, succ, buf)
            if st == NO_PATH:
                continue
            if st != OK:
                return st, flat[:top], bounds[: count + 1]
            if (
                pen < held_pen
                and _free_of(buf, length, used)
                and stable_chain(wp, grid_args, dist, buf, length)
            ):
                held, held_pen = count, pen
            flat = _append(flat, top, buf, length)
        top += length
        count += 1
        bounds[count] = top
    return OK, flat[:top], bounds[: count + 1]


@numba.njit(cache=True)
def _same(flat_a, a0, a1, flat_b, b0, b1):
    if a1 - a0 != b1 - b0:
        return False
    for j in range(a1 - a0):
        if flat_a[a0 + j] != flat_b[b0 + j]:
            return False
    return True


@numba.njit(cache=True)
def greedy_replace(
    flat, bounds, u, pool, pool_bounds, score, tables, max_states, k
):  # pragma: no cover
    """One coordinate step of the local search: try each pool path for vehicle ``u``.

    A candidate equal to vehicle u's current path is skipped; a team that scores more than
    ``score + 1e-12`` is kept at once (later candidates compete with it). Returns
    ``(status, flat, bounds, score, improved)``.
    """
    m = bounds.size - 1
    out = np.empty(m + 1)
    improved = False
    for c in range(pool_bounds.size - 1):
        c0, c1 = pool_bounds[c], pool_bounds[c + 1]
        if _same(pool, c0, c1, flat, bounds[u], bounds[u + 1]):
            continue
        length = c1 - c0
        trial = np.empty(flat.size - (bounds[u + 1] - bounds[u]) + length, dtype=np.int64)
        tb = np.empty(m + 1, dtype=np.int64)
        tb[: u + 1] = bounds[: u + 1]
        trial[: bounds[u]] = flat[: bounds[u]]
        trial[bounds[u] : bounds[u] + length] = pool[c0:c1]
        shift = length - (bounds[u + 1] - bounds[u])
        trial[bounds[u] + length :] = flat[bounds[u + 1] :]
        for j in range(u + 1, m + 1):
            tb[j] = bounds[j] + shift
        st, s = _score(trial, tb, 0, m, tables, max_states, k, out)
        if st != OK:
            return st, flat, bounds, score, improved
        if s > score + 1e-12:
            flat, bounds, score, improved = trial, tb, s, True
    return OK, flat, bounds, score, improved
