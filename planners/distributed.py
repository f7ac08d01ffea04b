"""A simulation of the asynchronous distributed Bellman-Ford algorithm of paper §5.2.

§5.2 chooses Bellman-Ford because its iteration (Eq. 8) "is very flexible with respect to the
choice of initial estimates and updates", which "allows an asynchronous, real-time distributed
implementation of the algorithm, which can tolerate changes in the link lengths ... as the
algorithm executes" (Bertsekas & Gallager 1992, §5.2.4). This module makes that concrete:

* every cell ``i`` is a node that keeps its label ``D_i`` and the last label it received
  from each neighbour ``j``, ``D_ij`` (possibly stale);
* when a node wakes up it sets ``D_i = min_j (d_ij + D_ij)`` (Eq. 8 with its local, stale
  information; ``D_T = 0`` at the target) and, if ``D_i`` changed, sends the new value to
  every neighbour;
* messages arrive after random delays, possibly out of order (a receiver keeps the newest
  value of each sender, by sequence number); a node wakes up a random time after a message
  arrives or one of its outgoing links changes, so nodes update in random order;
* link weights change mid-run by a schedule of :class:`MapChange`: at the change time the
  nodes whose outgoing links changed (the neighbours of the changed cells, since
  ``d_ij = w[j]``) learn the new weights and wake up.

The run is an event-driven simulation (a heap of message arrival, wake-up and change times)
compiled with numba (:mod:`planners.message_passing`), reproducible from a seed, and fast
enough for grids of ~100x100 cells. It reports the number of messages, the number of label
updates and the simulated time to converge, and samples ``max_i |D_i - D*_i|`` over time
against the cold labels ``D*`` of the weights in force (:func:`planners.cost_to_go`); planners
never plot: the convergence figure is ``uavthreat.experiments.figures.plot_convergence``.

Assumptions of §5.2 this relies on
----------------------------------
*ii) Symmetric links*: if ``(i, j)`` is a link so is ``(j, i)``; every grid here is symmetric
in adjacency (the weights are not: ``d_ij = w[j]``), so node ``i`` can send its label to the
very nodes whose labels it reads, and no link is one-way.

*i) Every cycle has positive length.* Under it, the asynchronous iteration converges to the
unique solution of Eq. 8 from *any* initial labels and after any changes of the weights.
With ``c = 0`` a cycle through zero-risk cells has length 0, and Eq. 8 has many solutions: a
plateau of zero-risk cells whose labels are too low keeps them, each cell being "supported"
by a neighbour, so the iteration can stop at wrong labels. What that means here:

- the run starts from ``D^0 = inf`` (``D_T = 0``), as Eq. 8. Then every finite label is the
  length of a real walk to the target, labels only fall, and the iteration converges to the
  exact labels even with zero-length cycles, as long as weights only fall;
- a *rise* makes some labels too low, which is the case of arbitrary initial labels. With
  ``c > 0`` every cycle has length ``>= 2c`` and the too-low labels count up to the right
  values (in steps of a cycle length, so a large rise costs many rounds); with ``c = 0`` they
  may never recover. So a schedule containing a rise requires ``c > 0`` (``strict=False``
  lifts the check, to show the failure);
- a cell cut off from the target by a rise (impassable cells, P(S) = 1) would count to
  infinity: §5.2 assumes a path from every node to the target, so a schedule that
  disconnects a cell that was connected is refused (``strict=True``).

Examples
--------
>>> from uavthreat_env import SquareGrid, RiskMap
>>> risk = RiskMap.from_kill_probability(SquareGrid(4, 4), 0.1)
>>> rise = MapChange(time=5.0, cells=[5, 6], p_kill=0.8)
>>> result = simulate_async_bellman_ford(risk, target=0, c=0.1, changes=[rise], seed=1)
>>> result.converged, result.messages > 0
(True, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.grid import Grid
from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import (
    as_generator,
    check_cell_ids,
    check_int,
    check_probabilities,
    check_real,
)

from .bellman_ford import cost_to_go
from .checks import check_risk
from .message_passing import Links, Nodes, Schedule, Timing, Trace, run_simulation
from .weights import check_c, link_weights

__all__ = ["MapChange", "AsyncBellmanFordResult", "NotSettledError", "simulate_async_bellman_ford"]


class NotSettledError(RuntimeError, ValueError):
    """The run did not settle within ``max_events``: a RuntimeError, and a ValueError naming
    ``max_events`` (the argument to raise)."""


@dataclass(frozen=True, eq=False)
class MapChange:
    """A report at simulated time ``time`` setting P(S) of ``cells`` (flat ids) to ``p_kill``.

    The links into those cells change weight (Eq. 6/7); their neighbours learn it at once.
    """

    time: float
    cells: ArrayLike
    p_kill: ArrayLike


@dataclass(frozen=True, eq=False)
class AsyncBellmanFordResult:
    """Outcome of :func:`simulate_async_bellman_ford`.

    Attributes
    ----------
    labels : (n_cells,) float64
        Final labels ``D_i`` of the nodes.
    reference : (n_cells,) float64
        Cold Bellman-Ford labels ``D*`` for the final weights (:func:`planners.cost_to_go`).
    converged : bool
        ``labels`` equal ``reference`` (relative tolerance 1e-9; inf where unreachable).
    messages, updates : int
        Messages sent and label computations (node wake-ups) in the whole run.
    messages_after_last_change, updates_after_last_change : int
        The same, counted from the last scheduled change (the cost of absorbing it).
    converge_time : float
        Simulated time of the last label change: from then on every label is final.
    time_after_last_change : float
        ``converge_time`` minus the time of the last change (time 0 without changes).
    change_times : (k,) float64
    trace_time, trace_max_error, trace_wrong : (s,) arrays
        Samples every ``sample_dt``: ``max |D - D*|`` over nodes where both are finite, and
        the number of nodes whose label is not (yet) ``D*``, against the cold labels of
        the weights in force at that time.
    """

    labels: NDArray[np.float64] = field(repr=False)
    reference: NDArray[np.float64] = field(repr=False)
    converged: bool
    messages: int
    updates: int
    messages_after_last_change: int
    updates_after_last_change: int
    converge_time: float
    time_after_last_change: float
    change_times: NDArray[np.float64] = field(repr=False)
    trace_time: NDArray[np.float64] = field(repr=False)
    trace_max_error: NDArray[np.float64] = field(repr=False)
    trace_wrong: NDArray[np.int64] = field(repr=False)


# --------------------------------------------------------------------------- driver
def _check_pair(name: str, value: object, low_min: float) -> tuple[float, float]:
    # two real numbers (a bool, string or complex is refused, not cast: float() parsed "1.5"
    # and dropped an imaginary part)
    pair = list(np.ravel(value)) if isinstance(value, np.ndarray) and value.ndim == 1 else None
    pair = list(value) if isinstance(value, (tuple, list)) else pair
    if pair is None or len(pair) != 2:
        raise ValueError(f"{name}={value!r} is not a (low, high) pair of times: e.g. (0.5, 1.5).")
    hint = "give a (low, high) pair of times, e.g. (0.5, 1.5)"
    lo, hi = (check_real(f"{name}[{k}]", v, finite=False, hint=hint) for k, v in enumerate(pair))
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < low_min or hi < lo or hi <= 0.0:
        raise ValueError(
            f"{name}={value!r} must satisfy {low_min} <= low <= high, high > 0, both finite "
            "(simulated time units)."
        )
    return lo, hi


def _reverse_slots(grid: Grid) -> NDArray[np.int64]:
    """``rev[i, k]``: the slot of ``i`` in the table of its neighbour ``nbr[i, k]``."""
    nbr = grid.neighbors
    rev = np.full(nbr.shape, -1, dtype=np.int64)
    for k in range(nbr.shape[1]):
        ok = nbr[:, k] >= 0
        i = np.flatnonzero(ok)
        j = nbr[i, k]
        back = nbr[j] == i[:, None]  # (m, D): where j lists i
        rev[i, k] = np.argmax(back, axis=1)
    return rev


def _check_changes(risk: RiskMap, changes: object, c: float) -> tuple[list[float], list[RiskMap]]:
    """Validate the schedule; return the change times and the map of every phase."""
    if changes is None:
        changes = ()
    if not isinstance(changes, Sequence) or isinstance(changes, (str, bytes)):
        raise ValueError(f"changes={changes!r} is not a sequence of MapChange.")
    grid = risk.grid
    n = grid.n_cells
    times: list[float] = []
    maps = [risk]
    for k, ch in enumerate(changes):
        if not isinstance(ch, MapChange):
            raise ValueError(f"changes[{k}]={ch!r} is not a MapChange(time, cells, p_kill).")
        t = check_real(f"changes[{k}].time", ch.time, hint="give a time >= 0")
        if t < 0.0 or (times and t < times[-1]):
            raise ValueError(
                f"changes[{k}].time={ch.time!r} must be finite, >= 0 and not before the previous "
                "change: give the schedule in time order."
            )
        idx = check_cell_ids(f"changes[{k}].cells", ch.cells, n, ndim=None).reshape(-1)
        # real probabilities (a complex, bool or string P(S) is refused, not cast)
        p = check_probabilities(f"changes[{k}].p_kill", ch.p_kill)
        try:
            p = np.broadcast_to(p, idx.shape)
        except ValueError:
            raise ValueError(
                f"changes[{k}].p_kill={ch.p_kill!r} does not fit its {idx.size} cells: give one "
                "P(S) per cell or a scalar."
            ) from None
        times.append(t)
        maps.append(maps[-1].with_p_kill(idx, p))
    return times, maps


# Public keywords with a numpy docstring: alike in shape to other functions' (the scenario
# factories, plan_time_expanded) only.
def simulate_async_bellman_ford(
    risk: RiskMap,
    target: object,
    c: float = 0.1,
    changes: Sequence[MapChange] = (),
    *,
    seed: int | np.random.Generator = 0,
    delay: tuple[float, float] = (0.5, 1.5),
    wake_delay: float = 1.0,
    sample_dt: float = 1.0,
    max_events: int = 200_000_000,
    strict: bool = True,
) -> AsyncBellmanFordResult:
    """Run the asynchronous distributed Bellman-Ford of §5.2 on the cells of ``risk``.

    Parameters
    ----------
    risk : RiskMap
        The initial map; link weights by Eq. 6/7 (:func:`planners.link_weights`).
    target : (row, col) or int
        The node every label measures the distance to (``D_T = 0``).
    c : float
        Per-move constant of Eq. 7. Must be ``> 0`` if ``changes`` raise any weight (see the
        module docstring: zero-length cycles), unless ``strict=False``.
    changes : sequence of MapChange
        Schedule of reports, in time order [simulated time].
    seed : int or numpy.random.Generator
        Source of the message delays and wake-up times; the same seed gives the same run.
    delay : (low, high)
        Message delays are uniform in this range [simulated time].
    wake_delay : float
        A node recomputes its label a uniform time in ``[0, wake_delay]`` after an input
        changes (the random order of the updates) [simulated time].
    sample_dt : float
        Spacing of the convergence samples [simulated time]; doubled (and every other sample
        dropped) whenever 4096 samples are full.
    max_events : int
        Safety bound on the number of events; exceeding it raises ``RuntimeError``.
    strict : bool
        Refuse schedules that break the assumptions of §5.2 (rises with ``c = 0``, changes
        that cut connected cells off the target).

    Returns
    -------
    AsyncBellmanFordResult
    """
    risk = check_risk(risk)
    c = check_c(c)
    grid = risk.grid
    t_cell = grid.cell_of("target", target)
    timing, dt = _check_timing(delay, wake_delay, sample_dt, max_events)
    if seed is None:  # a run is reproducible from its seed (module docstring)
        raise ValueError("seed=None: give an int >= 0 or a numpy.random.Generator.")
    rng = as_generator(seed, "seed")
    if not isinstance(strict, (bool, np.bool_)):
        raise ValueError(f"strict={strict!r} is not a bool: give True or False.")

    times, maps = _check_changes(risk, changes, c)
    weights = [link_weights(m, c) for m in maps]
    refs = np.stack([cost_to_go(grid, w, t_cell).distance for w in weights])
    if strict:
        _check_assumptions(grid, c, weights, refs)
    n = grid.n_cells
    nbr = np.ascontiguousarray(grid.neighbors, dtype=np.int64)
    degree = nbr.shape[1]
    # D^0 = inf everywhere but the target (Eq. 8); nothing received yet.
    nodes = Nodes(
        np.full(n, np.inf),
        np.full((n, degree), np.inf),
        np.zeros((n, degree), dtype=np.int64),
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.bool_),
    )
    links = Links(weights[0].copy(), nbr, _reverse_slots(grid), t_cell)
    n_samples = 4096
    trace = Trace(np.empty(n_samples), np.empty(n_samples), np.empty(n_samples, dtype=np.int64))
    sched = _schedule(times, weights, refs)
    out = run_simulation(rng, nodes, links, sched, times, dt, timing, trace)
    if out is None:
        raise NotSettledError(
            f"the simulation did not settle within max_events={timing.max_events} events; "
            "raise it or check that the schedule keeps every cell connected with c > 0."
        )
    D = nodes.D
    final = refs[-1]
    both_inf = np.isinf(D) & np.isinf(final)
    close = np.isclose(D, final, rtol=1e-9, atol=1e-12) | both_inf
    last_change = times[-1] if times else 0.0
    k = out.samples
    return AsyncBellmanFordResult(
        labels=D,
        reference=final.copy(),
        converged=bool(close.all()),
        messages=out.messages,
        updates=out.updates,
        messages_after_last_change=out.messages_after_last_change,
        updates_after_last_change=out.updates_after_last_change,
        converge_time=out.last_label_change,
        time_after_last_change=max(0.0, out.last_label_change - last_change),
        change_times=np.asarray(times, dtype=np.float64),
        trace_time=trace.t[:k].copy(),
        trace_max_error=trace.err[:k].copy(),
        trace_wrong=trace.wrong[:k].copy(),
    )


def _check_timing(
    delay: object, wake_delay: object, sample_dt: object, max_events: object
) -> tuple[Timing, float]:
    """The run's :class:`Timing` and the sample spacing, checked (see the parameters of
    :func:`simulate_async_bellman_ford`)."""
    lo, hi = _check_pair("delay", delay, 0.0)
    wake_hi = check_real("wake_delay", wake_delay, 0.0, hint="give a time >= 0 [simulated time]")
    dt = check_real("sample_dt", sample_dt, 0.0, hint="give a time > 0 [simulated time]")
    if dt == 0.0:
        raise ValueError(f"sample_dt={sample_dt!r} must be > 0 [simulated time].")
    max_events = check_int("max_events", max_events, lo=1, hi=2**62)  # an int64 in the kernel
    return Timing(lo, hi, wake_hi, 1e-9, max_events), dt


def _check_assumptions(
    grid: Grid, c: float, weights: list[NDArray[np.float64]], refs: NDArray[np.float64]
) -> None:
    """Refuse a schedule that breaks the assumptions of §5.2 (``strict``, module docstring)."""
    for k in range(1, len(weights)):
        if c == 0.0 and np.any(weights[k] > weights[k - 1]):
            raise ValueError(
                f"changes[{k - 1}] raises link weights while c=0: zero-risk cells then form "
                "zero-length cycles (§5.2 assumes every cycle has positive length) and labels "
                "made too low by the rise may never recover. Use c > 0."
            )
        # A cell that loses its route but keeps a passable neighbour exchanges finite labels
        # with it forever (count to infinity); an isolated cell just computes inf.
        nb = grid.neighbors
        passable_nb = ((nb >= 0) & np.isfinite(weights[k][np.maximum(nb, 0)])).any(axis=1)
        cut = np.isfinite(refs[k - 1]) & ~np.isfinite(refs[k]) & passable_nb
        if cut.any():
            cell = int(np.flatnonzero(cut)[0])
            raise ValueError(
                f"changes[{k - 1}] cuts cell {grid.row_col(cell)} off the target: its label would "
                "count to infinity (§5.2 assumes a path from every node to the target). "
                "Keep a passable route, or use strict=False."
            )


def _schedule(
    times: list[float], weights: list[NDArray[np.float64]], refs: NDArray[np.float64]
) -> Schedule:
    """The :class:`Schedule` of the changes between the weights of consecutive phases."""
    ch_ptr = np.zeros(len(times) + 1, dtype=np.int64)
    cells_list, w_list = [], []
    for k in range(len(times)):
        changed = np.flatnonzero(weights[k + 1] != weights[k])
        cells_list.append(changed)
        w_list.append(weights[k + 1][changed])
        ch_ptr[k + 1] = ch_ptr[k] + changed.size
    ch_cells = np.concatenate(cells_list).astype(np.int64) if cells_list else np.zeros(0, np.int64)
    ch_w = np.concatenate(w_list) if w_list else np.zeros(0)
    return Schedule(ch_ptr, ch_cells, ch_w, refs)
