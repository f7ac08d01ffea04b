"""Cold-start cost-to-go labels (Eq. 8) by a bucket queue (Dial's algorithm), compiled with numba.

The labels ``D_i`` of Eq. 8 (least cost from cell ``i`` to the target, moves weighted by the
weight of the entered cell, :mod:`planners.weights`) are computed by a label-setting search
from the target outward whose priority queue is an array of buckets of width ``delta``: a cell
of label ``D`` sits in bucket ``floor(D / delta)``, and buckets are emptied in increasing order.

Why it is exact
---------------
A cell taken from bucket ``b`` offers ``w[u] + D_u`` to its neighbours. When ``delta`` is at
most the least link weight (Dinitz's choice, which ``c > 0`` of Eq. 7 provides as a floor),
every offer lands in a later bucket, so no cell of the current bucket can still be lowered:
the bucket's cells are final in any order, each is taken once, and no heap is needed. With
lighter links (zero-risk cells when ``c = 0``, or a ``delta`` raised to bound the number of
buckets) an offer can land in the current bucket; the improved cell is then queued there again
and the bucket is emptied as a FIFO label-correcting queue (Bellman-Ford-Moore restricted to
one bucket). Labels in later buckets are at least ``(b + 1) delta``, so they cannot lower the
current bucket's cells: the result is exact either way, and the number of re-takes is
counted; if it exceeds a few per cell the caller falls back to :mod:`planners.bellman_ford`'s
sweeps.

Why it is fast
--------------
Buckets are chunked lists (``CHUNK`` cells per contiguous block), so taking and adding cells
is sequential memory traffic, and the few buckets alive at a time (the wavefront, ``nb``
slots reused circularly, ``nb * delta`` > the largest finite weight) stay in cache. On a
1000x1000 map this settles every cell about once at a fraction of a binary heap's cost.

Successors
----------
A successor is set on every strict decrease of a label, so the successor graph stays a tree
rooted at the target on zero-weight plateaus. Among offers that tie (within rounding,
``_TIE``), a square-8 cell keeps an edge move rather than a diagonal one, which makes
equal-cost routes over uniform ground straight instead of zigzag (both cost the same under
Eq. 6/7, but the zigzag is longer to fly); the tie is only taken from a neighbour of lower
label, so no cycle can form. Every finite label is ``w[succ] + D[succ]`` (up to ``_TIE``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from uavthreat_env.grid import Grid

from .kernels import grid_args, neighbor

__all__ = [
    "BucketArgs",
    "BucketSolver",
    "bucket_cost_to_go",
    "bucket_pair_labels",
    "bucket_width",
    "plan_cells",
    "pool_chunks",
    "settles_once",
    "stable_chain",
    "NO_PATH",
]

#: Cells per chunk of a bucket list.
CHUNK = 128
#: Most bucket slots: ``delta`` is raised to ``max weight / MAX_BUCKETS`` if needed.
MAX_BUCKETS = 1 << 14
#: Re-takes allowed per cell before giving up for the sweeps (label correction gone wild).
MAX_TAKES_PER_CELL = 4
# Relative gap under which two offers are a tie (the rounding of sums of equal weights taken
# in another order); a path chosen through ties costs at most about (moves) * _TIE more.
_TIE = 1e-13
# Largest bucket index (int32 bookkeeping).
_MAX_INDEX = 2**31 - 2
# Status codes of the kernel.
_OK, _NO_CHUNKS, _TOO_MANY_TAKES, _INDEX_OVERFLOW = 0, 1, 2, 3


class BucketArgs(NamedTuple):
    """A :class:`BucketSolver`'s grid, tables and scratch as its kernels take them
    (:meth:`BucketSolver.kernel_args`). The kernels called from Python take it as a plain
    tuple and name it again (:mod:`planners.kernels`, "Crossing into numba")."""

    rows: int
    cols: int
    off: NDArray[np.int64]  # (2, D, 2) neighbour offsets (planners.kernels.GridArgs)
    edge: NDArray[np.bool_]  # (D,) the short (edge) moves of a square-8 grid, else all False
    inb: NDArray[np.int32]  # (n,) scratch: the bucket of a cell's live entry, -1 if none
    ccell: NDArray[np.int32]  # (chunks, CHUNK) [cell] the chunk pool: cells of each chunk
    cnext: NDArray[np.int32]  # (chunks,) the next chunk of a bucket's list, -1 at its end
    cfill: NDArray[np.int32]  # (chunks,) cells in each chunk
    max_takes: int  # [takes] re-takes allowed before the search gives up
    max_buckets: float  # most bucket slots (MAX_BUCKETS when the args were made)


@numba.njit(cache=True)
def _weight_range(w):
    """``(least positive finite weight, largest finite weight)``; ``(inf, 0)`` if none."""
    low = np.inf
    high = 0.0
    for j in range(w.shape[0]):
        x = w[j]
        if x < np.inf:
            if x > high:
                high = x
            if 0.0 < x < low:
                low = x
    return low, high


@numba.njit(cache=True)
def _bucket_search(w, args, lex, target, delta, nb, dist, moves, succ):
    """Labels toward ``target`` by the bucket queue; returns ``(status, updates, takes)``.

    ``args`` is a :class:`BucketArgs`: its ``edge`` moves replace a diagonal one among
    equal-cost successors (see the module docstring), its chunk pool holds the buckets'
    lists, and ``max_takes`` bounds the re-takes. Buckets are ``delta`` wide, ``nb`` slots
    (:func:`bucket_width`). With ``lex`` the labels are pairs ``(dist, moves)`` compared
    lexicographically (least cost, then fewest moves; ``moves`` (n,) float64 all inf is filled
    in), the labels of :mod:`planners.dstar_lite`; without it ``moves`` is not touched.
    ``dist`` (n,) all inf and ``succ`` (n,) all -1 are filled in. A status other than 0 means
    the labels are unfinished (out of chunks, too many re-takes, bucket index overflow).
    """
    rows, cols, off, edge, inb, ccell, cnext, cfill, max_takes, _ = args
    n = rows * cols
    ndir = off.shape[1]
    chunk = ccell.shape[1]
    ccap = ccell.shape[0]
    flat = np.empty((2, ndir), dtype=np.int64)  # neighbour offsets of interior cells
    for p in range(2):
        for k in range(ndir):
            flat[p, k] = off[p, k, 0] * cols + off[p, k, 1]
    bhead = np.full(nb, -1, dtype=np.int32)
    btail = np.full(nb, -1, dtype=np.int32)
    for i in range(n):
        inb[i] = -1
    inv = 1.0 / delta
    dist[target] = 0.0
    if lex:
        moves[target] = 0.0
    ccell[0, 0] = target
    cfill[0] = 1
    cnext[0] = -1
    bhead[0] = 0
    btail[0] = 0
    inb[target] = 0
    cfree = -1
    ctop = 1
    live = 1  # entries in the buckets, stale ones included
    cur = 0  # absolute index of the bucket being emptied
    updates = 0
    takes = 0
    while live > 0:
        s = cur % nb
        while bhead[s] < 0:
            cur += 1
            s = cur % nb
        ch = bhead[s]
        idx = 0
        while ch >= 0:
            while idx < cfill[ch]:  # re-read: cells may be appended to this very chunk
                u = ccell[ch, idx]
                idx += 1
                live -= 1
                if inb[u] != cur:
                    continue  # stale: u was lowered into an earlier bucket and taken there
                inb[u] = -1
                takes += 1
                if takes > max_takes:
                    return _TOO_MANY_TAKES, updates, takes
                cand = w[u] + dist[u]
                if not cand < np.inf:
                    continue
                cand_moves = moves[u] + 1.0 if lex else 0.0
                scaled = cand * inv
                if scaled > _MAX_INDEX:
                    return _INDEX_OVERFLOW, updates, takes
                b = np.int32(scaled)
                s2 = b % nb
                r = u // cols
                c = u - r * cols
                par = r & 1
                interior = 0 < r < rows - 1 and 0 < c < cols - 1
                for k in range(ndir):
                    if interior:
                        i = u + flat[par, k]
                    else:
                        i = neighbor(r, c, k, off, rows, cols)
                        if i < 0:
                            continue
                    di = dist[i]
                    if not cand < di:
                        if lex:
                            if not (cand == di and cand_moves < moves[i]):
                                continue
                        else:
                            # A tie: prefer an edge move to a diagonal one, so equal-cost routes
                            # run straight. u's label is lower (w[u] > 0): the tree stays a tree.
                            if edge[k] and cand <= di + _TIE * di and dist[u] < di:
                                d = succ[i] - i
                                if d != 1 and d != -1 and d != cols and d != -cols:
                                    succ[i] = u
                            continue
                    if lex:
                        moves[i] = cand_moves
                    dist[i] = cand
                    succ[i] = u
                    updates += 1
                    if inb[i] == b:
                        continue  # already queued in that bucket: it reads dist when taken
                    inb[i] = b
                    t = btail[s2]
                    if t < 0 or cfill[t] == chunk:
                        if cfree >= 0:
                            t2 = cfree
                            cfree = cnext[t2]
                        elif ctop < ccap:
                            t2 = ctop
                            ctop += 1
                        else:
                            return _NO_CHUNKS, updates, takes
                        cfill[t2] = 0
                        cnext[t2] = -1
                        if t < 0:
                            bhead[s2] = t2
                        else:
                            cnext[t] = t2
                        btail[s2] = t2
                        t = t2
                    ccell[t, cfill[t]] = i
                    cfill[t] += 1
                    live += 1
            nxt = cnext[ch]
            cnext[ch] = cfree  # the chunk is done: back to the pool
            cfree = ch
            ch = nxt
            idx = 0
        bhead[s] = -1
        btail[s] = -1
        cur += 1
    return _OK, updates, takes


def bucket_width(weights: NDArray[np.float64]) -> tuple[float, int]:
    """``(delta, nb)``: bucket width and number of bucket slots for these link weights.

    ``delta`` is the least positive finite weight (shrunk by 1e-9 against rounding), raised
    to ``max weight / MAX_BUCKETS`` when that is larger; ``nb * delta`` exceeds every finite
    weight, so the live buckets never wrap onto each other.
    """
    delta, nb = _width(weights, float(MAX_BUCKETS))
    return float(delta), int(nb)


@numba.njit(cache=True)
def _width(w, max_buckets):
    """:func:`bucket_width`, compiled (the team kernels size each solve with it)."""
    low, high = _weight_range(w)
    return _width_of(low, high, max_buckets)


@numba.njit(cache=True)
def _width_of(low, high, max_buckets):
    """:func:`_width` from :func:`_weight_range`'s ``(low, high)``."""
    if not high > 0.0:
        return 1.0, 2  # every finite weight is 0: one bucket, a breadth-first search
    delta = max(low * (1.0 - 1e-9), high / max_buckets)
    return delta, int(math.ceil(high / delta)) + 2


def _initial_chunks(n: int, nb: int) -> int:
    """Chunks for about two entries per cell plus one part-filled chunk per live bucket."""
    return (2 * n) // CHUNK + min(nb, n) + 64


def pool_chunks(n: int) -> int:
    """Chunks enough for the first try of a solve of any weights on ``n`` cells (the most
    bucket slots), for compiled loops that run many solves on one pool."""
    return _initial_chunks(n, MAX_BUCKETS + 2)


class BucketSolver:
    """The bucket queue of one grid, with its tables and scratch kept for repeated solves.

    Many solves on one grid (the team planners' penalty sweeps, :mod:`planners.team.queries`) then
    pay only for the search itself; a single solve is :func:`bucket_cost_to_go`.
    """

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self._rows, self._cols, self._off = grid_args(grid)
        steps = grid.step_lengths
        self._edge = np.ascontiguousarray(steps < steps.max() - 1e-9)  # square-8: axis moves
        self._inb = np.empty(grid.n_cells, dtype=np.int32)
        self._moves1 = np.full(1, np.inf)
        self._chunks = 0
        self._pool: tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.int32]] | None = None

    def kernel_args(self, chunks: int) -> BucketArgs:
        """The :class:`BucketArgs` of :func:`plan_cells`: a pool of its own of ``chunks`` chunks
        (:func:`pool_chunks`; it does not grow, a search that runs out is handed back), the
        re-take budget and the bucket count of :meth:`solve` (read now, as :meth:`solve` reads
        them)."""
        pool = (
            np.empty((chunks, CHUNK), dtype=np.int32),
            np.empty(chunks, dtype=np.int32),
            np.empty(chunks, dtype=np.int32),
        )
        return self._args(pool)

    def _args(self, pool: tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.int32]]):
        max_takes = MAX_TAKES_PER_CELL * self.grid.n_cells
        return BucketArgs(
            self._rows, self._cols, self._off, self._edge, self._inb, *pool, max_takes,
            float(MAX_BUCKETS),
        )  # fmt: skip

    def _pool_of(self, chunks: int):
        if self._pool is None or self._chunks < chunks:
            self._chunks = chunks
            self._pool = (
                np.empty((chunks, CHUNK), dtype=np.int32),
                np.empty(chunks, dtype=np.int32),
                np.empty(chunks, dtype=np.int32),
            )
        return self._pool

    def solve(self, w: NDArray[np.float64], target: int, lex: bool = False):
        """``(distance, moves, successor, updates)`` toward ``target``, or None (gave up).

        ``moves`` is filled only with ``lex`` (D* Lite's pairs); see :func:`bucket_cost_to_go`
        and :func:`bucket_pair_labels`.
        """
        n = self.grid.n_cells
        delta, nb = bucket_width(w)
        dist = np.full(n, np.inf)
        moves = np.full(n, np.inf) if lex else self._moves1
        succ = np.full(n, -1, dtype=np.int32)
        # Live entries are about one per cell (a few more for stale ones), plus a part-filled
        # chunk per live bucket; the pool grows (and the search restarts) in the rare case it
        # runs out.
        chunks = _initial_chunks(n, nb)
        while True:
            args = tuple(self._args(self._pool_of(chunks)))
            status, updates, _ = _bucket_search(w, args, lex, target, delta, nb, dist, moves, succ)
            if status == _OK:
                return dist, moves, succ, int(updates)
            if status != _NO_CHUNKS:
                return None
            chunks = 2 * max(chunks, self._chunks)
            dist.fill(np.inf)
            moves.fill(np.inf)
            succ.fill(-1)


#: Status of :func:`plan_cells` when the origin cannot reach the target.
NO_PATH = 4
_BROKEN_CHAIN = 5


@numba.njit(cache=True)
def plan_cells(w, args, target, origin, dist, succ, out):  # pragma: no cover - compiled
    """One cold plan inside a compiled loop: the labels of :meth:`BucketSolver.solve` on ``w``
    and the successor chain from ``origin``, written to ``out``; returns ``(status, length)``.

    The same search, bucket width and re-take budget as :meth:`BucketSolver.solve`, so the
    cells are those of ``plan_path``'s Bellman-Ford. ``status`` 0 is done, :data:`NO_PATH` an
    unreachable target, anything else a search the caller must redo through
    :meth:`BucketSolver.solve` and its fallback (out of chunks, too many re-takes).
    ``args`` is :meth:`BucketSolver.kernel_args`; ``dist`` and ``succ`` (n,) are scratch,
    ``out`` (n,) int64.
    """
    args = BucketArgs(*args)
    delta, nb = _width(w, args.max_buckets)
    dist[:] = np.inf
    succ[:] = -1
    moves = np.empty(1)  # unused without lex
    status, _, _ = _bucket_search(w, args, False, target, delta, nb, dist, moves, succ)
    if status != _OK:
        return status, 0
    if not dist[origin] < np.inf:
        return NO_PATH, 0
    i = origin
    k = 0
    out[0] = i
    n = args.rows * args.cols
    while i != target:  # succ is a tree rooted at the target: the chain ends there
        i = succ[i]
        k += 1
        if i < 0 or k >= n:
            return _BROKEN_CHAIN, 0  # never for finished labels; the caller's checks say why
        out[k] = i
    return _OK, k + 1


#: Largest label / bucket width for which :func:`settles_once` vouches for the bucket
#: indices (the rounding of ``label / delta`` stays far below the 1e-9 shrink of ``delta``).
_SAFE_SPAN = 1e6


@numba.njit(cache=True)
def settles_once(w, args):  # pragma: no cover - compiled
    """True when :func:`plan_cells` on ``w`` provably finishes (never hands back).

    It does when the search is label-setting: every finite weight is > 0 and the bucket
    width is the least weight (shrunk by 1e-9), not raised by ``MAX_BUCKETS``, so every offer
    lands in a later bucket (the sum of the finite weights, which bounds every label, is
    under ``_SAFE_SPAN`` widths, so rounding cannot move an offer back into the current
    bucket, nor overflow the index); then each cell is taken once (``n`` takes, within the
    re-take budget) and makes at most one offer per direction, so the entries fit in the pool
    (at most ``(1 + n D) / CHUNK`` full chunks plus one part-filled chunk per bucket slot).
    """
    args = BucketArgs(*args)
    max_takes, max_buckets = args.max_takes, args.max_buckets
    n = args.rows * args.cols
    total = 0.0
    low = np.inf
    high = 0.0
    for j in range(n):  # _weight_range's (low, high), the sum, and no zero weight, in one pass
        x = w[j]
        if x < np.inf:
            if not x > 0.0:
                return False  # a zero weight: offers into the current bucket, re-takes
            total += x
            if x > high:
                high = x
            if x < low:
                low = x
    if not low < np.inf or high / max_buckets > low * (1.0 - 1e-9):
        return False
    delta, nb = _width_of(low, high, max_buckets)
    if total / delta > _SAFE_SPAN or max_takes < n:
        return False
    return (1 + n * args.off.shape[1]) // args.ccell.shape[1] + 1 + nb <= args.ccell.shape[0]


@numba.njit(cache=True)
def stable_chain(w, args, dist, chain, length):  # pragma: no cover - compiled
    """True when the successor chain ``chain[:length]`` of labels ``dist`` on ``w`` is the one
    every search of :func:`plan_cells` that finishes picks on any weights ``w2 >= w`` equal to
    ``w`` on the cells the chain enters (the same path for a larger penalty elsewhere).

    Such a search's labels are least path costs (see the module docstring): ``>= dist``
    everywhere, and equal to ``dist`` on the chain, whose cost is unchanged, when each cell's
    label is exactly its successor's offer ``w[s] + dist[s]`` (checked). A successor is set by
    the first offer of the least label and then changes only by the edge-move tie rule, and
    offers only rise. So the chain is kept when, at each of its cells, every other neighbour's
    offer is above the tie tolerance of the label (four times ``_TIE``, for margin), or is a
    diagonal one while the successor is an edge move (which the tie rule prefers, whichever
    comes first). Offers to a cell come from its neighbours: grid moves are symmetric.
    """
    rows, cols, off, edge = args[0], args[1], args[2], args[3]  # (BucketArgs)
    for j in range(length - 1):
        x = chain[j]
        s = chain[j + 1]
        d = dist[x]
        if w[s] + dist[s] != d:
            return False  # chosen by a tie: the label is another neighbour's offer
        limit = d + 4.0 * _TIE * d
        r = x // cols
        c = x - r * cols
        s_edge = False
        for k in range(off.shape[1]):
            if neighbor(r, c, k, off, rows, cols) == s:
                s_edge = edge[k]
        for k in range(off.shape[1]):
            u = neighbor(r, c, k, off, rows, cols)
            if u < 0 or u == s:
                continue
            if not w[u] + dist[u] > limit and not (s_edge and not edge[k]):
                return False
    return True


def bucket_cost_to_go(
    grid: Grid, w: NDArray[np.float64], target: int
) -> tuple[NDArray[np.float64], NDArray[np.int32], int] | None:
    """Exact labels ``(distance, successor, updates)`` toward ``target``, or None.

    ``w`` are checked link weights (:func:`planners.weights.check_weights`), ``target`` a
    flat id. None when the bucket queue gave up (label correction beyond
    ``MAX_TAKES_PER_CELL`` re-takes per cell, or labels too large for its bucket index):
    the caller then uses the sweeps, which are exact for any weights.
    """
    out = BucketSolver(grid).solve(w, target)
    return None if out is None else (out[0], out[2], out[3])


def bucket_pair_labels(
    grid: Grid, w: NDArray[np.float64], target: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Exact lexicographic labels ``(cost, moves)`` toward ``target`` (D* Lite's), or None.

    ``cost`` is the least cost to the target (Eq. 8) and ``moves`` the fewest moves among the
    least-cost paths; ``(inf, inf)`` where the target is unreachable. None as for
    :func:`bucket_cost_to_go`.
    """
    out = BucketSolver(grid).solve(w, target, lex=True)
    return None if out is None else (out[0], out[1])
