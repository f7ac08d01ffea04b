"""The typed state of D* Lite's kernels and the guided query's.

Each type groups arrays that travel together. numba compiles a NamedTuple as a struct:
attribute access costs nothing, the arrays stay writable, and the kernels, compiled without
numba's runtime (:data:`planners.kernels.NO_NRT`), pass them on without reference counting.
``n`` is the number of cells; a pair is ``(cost, moves)`` compared lexicographically
(:mod:`planners.dstar_lite.pair_kernels`); [cost] is the Eq. 6/7 link weight summed along moves
(for ``c = 0``, minus the log of a survival), [moves] a count of moves, [cell] a flat cell id.
The types of one query's scalars (:class:`Query`, :class:`QueryWeights`) are made per call; the
per-cell arrays once per planner (:func:`query_arrays`).

The kernels called from Python per plan take these as plain tuples and name them again on
their first line (:mod:`planners.kernels`, "Crossing into numba"). The guided query's kernels
take the query's scalars ``q`` last: with ``q`` first the query's kernel ran about 30% slower
(measured on the same inputs; the x86-64 calling convention passes the first arguments in
registers, and the code LLVM made around the search loop came out worse).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Flood", "KeyHeap", "KeyTerms", "PairLabels", "Query", "QueryScratch", "QueryWeights",
    "RepairLog", "RepairStop", "Route", "new_key_heap", "query_arrays",
]  # fmt: skip


# --------------------------------------------------------------------------- D* Lite
class PairLabels(NamedTuple):
    """D* Lite's labels toward the target: ``g`` and ``rhs`` of every cell as pairs (the
    Bellman-Ford labels ``D_s`` of Eq. 8 with a moves part); ``(inf, inf)`` unknown."""

    gc: NDArray[np.float64]  # (n,) [cost] g
    gh: NDArray[np.float64]  # (n,) [moves] g
    rc: NDArray[np.float64]  # (n,) [cost] rhs, the one-step lookahead min((w, 1) + g)
    rh: NDArray[np.float64]  # (n,) [moves] rhs


class KeyHeap(NamedTuple):
    """An indexed binary min-heap of cells with their keys of 4 floats inline (D* Lite's
    two-part key, each part a pair), for contiguous sifting."""

    cells: NDArray[np.int64]  # (n,) [cell] queued cells in heap order, [:size[0]]
    keys: NDArray[np.float64]  # (n, 4) their keys, in the same order
    slot: NDArray[np.int64]  # (n,) heap slot of each cell, -1 if not queued
    size: NDArray[np.int64]  # (1,) number of queued cells


class KeyTerms(NamedTuple):
    """The terms of D* Lite's CalculateKey besides the labels: the heuristic
    ``h(start, u) = (hscale * moves, moves)`` and the key modifier ``k_m``."""

    start: int  # [cell] s_start, the UAV's cell
    km: NDArray[np.float64]  # (2,) k_m as a pair
    hscale: float  # [cost per move] the least link weight, shrunk (tuning.H_SHRINK)
    metric: int  # the move metric of h: pair_kernels.SQUARE4, SQUARE8 or HEX


class RepairStop(NamedTuple):
    """When D* Lite's search (:func:`planners.dstar_lite.labelling.compute_shortest_path`)
    stops besides its own rule: with ``settle_all`` never before its queue is empty; while the
    least key's first pair is at most ``(cost, moves)``, the cost known within
    ``[cost_lo, cost_hi]`` (-inf: no such bound); past ``max_expanded`` cells, mid-repair."""

    settle_all: bool
    max_expanded: int  # [cells]
    cost_lo: float  # [cost]
    cost_hi: float  # [cost]
    moves: float  # [moves]


class RepairLog(NamedTuple):
    """The cells a repair expanded (the only ones whose ``g`` changed), while they fit."""

    cells: NDArray[np.int64]  # (m,) [cell] in order of expansion, [:meta[0]]
    meta: NDArray[np.int64]  # (2,) [cells written, 1 if some did not fit]


def new_key_heap(n: int) -> KeyHeap:
    """An empty :class:`KeyHeap` of ``n`` cells."""
    return KeyHeap(
        np.empty(n, dtype=np.int64),
        np.empty((n, 4)),
        np.full(n, -1, dtype=np.int64),
        np.zeros(1, dtype=np.int64),
    )


# --------------------------------------------------------------------------- guided query
class Query(NamedTuple):
    """The scalars of one guided query (:mod:`planners.dstar_lite.query`)."""

    start: int  # [cell] the UAV
    target: int  # [cell]
    qid: int  # this query's stamp: scratch is valid where stamped with it
    rid: int  # the previous route's stamp (Route), -1 for none
    fep: int  # this query's flood mark (Flood.free), 2..255
    metric: int  # the move metric of the bound of a fall (pair_kernels.moves)
    max_expanded: int  # [cells] work bound: past it the query gives up
    extra: int  # [cells] searched past a clean cell off the route for one on it
    flood_after: int  # [cells] free cells of one cost taken ...
    flood_ahead: int  # [moves] ... with keys this far above the first one's: flood
    flood_most: int  # [cells] free cells of one cost taken: flood anyway (<= 0: never)
    flood_check: int  # [cells] flooded before the first clean-route check


class QueryWeights(NamedTuple):
    """The weights a query plans on (``w + pen``) and how they stand to the labels' weights
    ``wref``: nowhere lower but at a few fallen cells, whose bound the heuristic takes
    (:func:`planners.dstar_lite.frontier.lower_label`)."""

    w: NDArray[np.float64]  # (n,) [cost] current link weights (into each cell)
    pen: NDArray[np.float64]  # (n,) [cost] this plan's penalty, >= 0 (zeros for none)
    wref: NDArray[np.float64]  # (n,) [cost] the weights the labels are exact for
    fall: NDArray[np.int64]  # (f,) [cell] cells whose weight fell below wref
    fall_cost: NDArray[np.float64]  # (f,) [cost] w + pen + g there
    fall_moves: NDArray[np.float64]  # (f,) [moves] g there


class QueryScratch(NamedTuple):
    """A query's per-cell scratch, stamped with its id (nothing is reset between queries)."""

    ac: NDArray[np.float64]  # (n,) [cost] best pair from the start, where seen == qid
    ah: NDArray[np.float64]  # (n,) [moves]
    pred: NDArray[np.int64]  # (n,) [cell] predecessor on that best route, -1 at the start
    seen: NDArray[np.int64]  # (n,) stamp: reached (ac, ah, pred valid)
    closed: NDArray[np.int64]  # (n,) stamp: settled
    verdict: NDArray[np.int8]  # (n,) the clean-route check's: 1 clean, 2 not, where vstamp
    vstamp: NDArray[np.int64]  # (n,) stamp: verdict valid
    stack: NDArray[np.int64]  # (n,) [cell] cells of a walk, or lowered by a flood's way in


class Route(NamedTuple):
    """The previous route, stamped by :func:`planners.dstar_lite.route.route_suffix`."""

    stamp: NDArray[np.int64]  # (n,) the route's id on its cells
    next: NDArray[np.int64]  # (n,) [cell] the next cell on the route, -1 at the target
    cost: NDArray[np.float64]  # (n,) [cost] the rest of the route to the target
    moves: NDArray[np.float64]  # (n,) [moves] the same
    near: NDArray[np.int64]  # (n,) the route's id on the cells next to it


class Flood(NamedTuple):
    """A plateau of free moves and the query's flood of it (:mod:`planners.dstar_lite.flood`)."""

    free: NDArray[np.uint8]  # (n,) 0 not free (weight > 0), 1 free, else a flood's mark
    cells: NDArray[np.int64]  # (n,) [cell] flooded cells breadth first; moves out from the top
    level: NDArray[np.int32]  # (n,) [moves] from the start, of flooded cells
    ways: NDArray[np.int64]  # (n,) [cell] free cells the search took: the ways in


def query_arrays(n: int, free: NDArray[np.uint8]) -> tuple[QueryScratch, KeyHeap, Route, Flood]:
    """A query's per-cell arrays for ``n`` cells, every page written now: ``np.zeros`` and
    ``np.empty`` only reserve them, and a query's walks along the labelled routes touch a page
    per row of the map, whose first-touch faults would cost a replan more than the query (tens
    of ms on 1000x1000). Zeros are a valid start for every array but the heap's slots (-1).
    ``free``: the planner's free moves (:class:`Flood`)."""

    def zeros(dtype=np.float64, shape=n):
        a = np.empty(shape, dtype=dtype)
        a.fill(0)
        return a

    scratch = QueryScratch(
        zeros(), zeros(), zeros(np.int64), zeros(np.int64), zeros(np.int64), zeros(np.int8),
        zeros(np.int64), zeros(np.int64),
    )  # fmt: skip
    # the query's own heap: D* Lite's may hold a repair in progress
    heap = KeyHeap(
        zeros(np.int64), zeros(shape=(n, 4)), np.full(n, -1, dtype=np.int64), zeros(np.int64, 1)
    )
    route = Route(zeros(np.int64), zeros(np.int64), zeros(), zeros(), zeros(np.int64))
    flood = Flood(free, zeros(np.int64), zeros(np.int32), zeros(np.int64))
    return scratch, heap, route, flood
