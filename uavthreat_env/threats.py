"""Threat motion and map reports ( paper §6.3 "moving threats, changes in the map").

* :func:`move_threats` moves every present threat unit of the true field to a uniformly chosen
  neighbour with probability ``speed`` per step (stays otherwise).
* :func:`propagate_belief` pushes the commanders' belief P(E) through the same motion model,
  ``b'_j = 1 - prod_i (1 - b_i T_ij)`` with ``T_jj = 1 - speed`` and ``T_ij = speed / deg(i)``
  for the neighbours i of j (cells treated as independent, so the result stays in [0, 1]).
* :func:`fuse_report` simulates a sensor reading of every cell of the true field (detection
  rate ``p_detect``, false-alarm rate ``p_false_alarm``) and fuses it into the belief by Eq. 1
  (:func:`~uavthreat_env.risk.occupancy_posterior`).

The numba kernels take the simulator's own xoshiro256+ state (see :func:`uniform`); their
inputs are validated by :class:`uavthreat_env.sim.BatchSim` before every call.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from .risk import occupancy_posterior

__all__ = ["move_threats", "propagate_belief", "fuse_report", "reading_posterior", "uniform"]

_EPS = 1e-12  # belief margin used only where a report is certain and the belief says the opposite


@numba.njit(cache=True)
def uniform(rs):
    """A uniform double in [0, 1) from the xoshiro256+ state ``rs`` (4,) uint64, advanced in place.

    The kernels carry their own small generator because numba unboxes a numpy Generator in
    ~20 us per call, which would dominate a B = 1 step; ``rs`` is seeded from the simulator's
    ``numpy.random.Generator`` (see ``BatchSim.reset``), so every stream follows from the seed.
    """
    s0 = rs[0]
    s1 = rs[1]
    s2 = rs[2] ^ s0
    s3 = rs[3] ^ s1
    result = s0 + rs[3]
    t = s1 << np.uint64(17)
    rs[1] = s1 ^ s2
    rs[0] = s0 ^ s3
    rs[2] = s2 ^ t
    rs[3] = (s3 << np.uint64(45)) | (s3 >> np.uint64(19))
    return np.float64(result >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True)
def move_threats(stepped, truth, valid_nb, deg, speed, scratch, rs):
    """Each present unit moves to a uniform valid neighbour with probability ``speed``."""
    B, n = truth.shape
    for b in range(B):
        if not stepped[b]:
            continue
        for c in range(n):
            scratch[c] = 0
        for c in range(n):
            for _ in range(truth[b, c]):
                if deg[c] > 0 and uniform(rs) < speed:
                    j = int(uniform(rs) * deg[c])
                    if j >= deg[c]:
                        j = deg[c] - 1
                    scratch[valid_nb[c, j]] += 1
                else:
                    scratch[c] += 1
        for c in range(n):
            truth[b, c] = scratch[c]


@numba.njit(cache=True)
def propagate_belief(stepped, belief_occ, belief_row, valid_nb, deg, speed, scratch):
    """b'_j = 1 - prod_i (1 - b_i T_ij) with T_jj = 1 - speed, T_ij = speed / deg(i) (same motion model).

    A row equal to the last one pushed through (without evidence every episode's belief is the
    same function of its age, so in lockstep all rows are equal) takes that row's result, the
    same numbers bit for bit, at the cost of a comparison instead of a pass over the map.
    """
    B = stepped.shape[0]
    n = belief_occ.shape[1]
    last = np.empty((2, n))  # the last row pushed through, before and after
    have = False
    for b in range(B):
        if not stepped[b]:
            continue
        r = belief_row[b]
        if have:
            same = True
            for j in range(n):
                if belief_occ[r, j] != last[0, j]:
                    same = False
                    break
            if same:
                for j in range(n):
                    belief_occ[r, j] = last[1, j]
                continue
        for j in range(n):
            keep = 1.0 - belief_occ[r, j] * (1.0 - speed) if deg[j] > 0 else 1.0 - belief_occ[r, j]
            for k in range(deg[j]):
                i = valid_nb[
                    j, k
                ]  # adjacency is symmetric: j's neighbours are the cells that reach j
                keep *= 1.0 - belief_occ[r, i] * speed / deg[i]
            scratch[j] = 1.0 - keep
        for j in range(n):
            last[0, j] = belief_occ[r, j]
            v = min(max(scratch[j], 0.0), 1.0)
            last[1, j] = v
            belief_occ[r, j] = v
        have = True


def reading_posterior(
    y: NDArray[np.bool_], p_detect: float, p_false_alarm: float
) -> NDArray[np.float64]:
    """P(E | X) of one binary reading ``y`` alone, under the reference prior 1/2.

    With prior 1/2 this is the reading's likelihood ratio in probability form, so Eq. 1 with
    ``prior=0.5`` fuses it with any current belief exactly (Bayes' rule).
    """
    return np.where(
        y,
        p_detect / (p_detect + p_false_alarm),
        (1.0 - p_detect) / (2.0 - p_detect - p_false_alarm),
    )


def fuse_report(
    belief: NDArray[np.float64],
    present: NDArray[np.bool_],
    p_detect: float,
    p_false_alarm: float,
    rng: np.random.Generator,
    known: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """A report: read every cell of the true field once and fuse the reading by Eq. 1.

    Parameters
    ----------
    belief : (..., n) P(E) before the report.
    present : (..., n) bool, true threat presence.
    p_detect, p_false_alarm : reading 1 with these probabilities if present / absent.
    rng : the generator of the readings.
    known : (..., n) bool, optional; cells whose reading is replaced by an uninformative 1/2.

    Returns
    -------
    (..., n) P(E) after the report.
    """
    y = rng.random(present.shape) < np.where(present, p_detect, p_false_alarm)
    r = reading_posterior(y, p_detect, p_false_alarm)
    if known is not None:
        r = np.where(known, 0.5, r)
    # a certain reading against a certain belief would be a contradiction for Eq. 1: the truth wins
    bel = np.where((r == 1.0) & (belief == 0.0), _EPS, belief)
    bel = np.where((r == 0.0) & (bel == 1.0), 1.0 - _EPS, bel)
    return occupancy_posterior(np.stack([bel, r]), prior=0.5)
