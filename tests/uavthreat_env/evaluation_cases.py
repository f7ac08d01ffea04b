"""Shared cases of the evaluation tests: the §7 example map, random maps and walks, and the
brute-force oracle of the exact outcome (enumerating every presence configuration)."""

from __future__ import annotations

import itertools

import numpy as np

from uavthreat_env import RiskMap, SquareGrid


def brute_outcome(risk: RiskMap, paths) -> np.ndarray:
    """Enumerate every presence configuration of the visited cells (2**cells terms)."""
    paths = [np.asarray(p) for p in paths]
    m = len(paths)
    cells = np.unique(np.concatenate(paths))
    p = risk.p_occupied
    out = np.zeros(m + 1)
    for bits in itertools.product([0, 1], repeat=cells.size):
        e = dict(zip(cells.tolist(), bits, strict=True))
        weight = np.prod([p[c] if b else 1 - p[c] for c, b in e.items()])
        if weight == 0.0:
            continue
        q = {c: risk.p_kill_if_threat[c] if b else risk.p_kill_if_clear[c] for c, b in e.items()}
        dist = np.zeros(m + 1)
        dist[0] = 1.0
        for path in paths:  # given the presences the UAVs are independent: Poisson-binomial
            s = np.prod([1 - q[c] for c in path.tolist()])
            dist[1:] = dist[1:] * (1 - s) + dist[:-1] * s
            dist[0] *= 1 - s
        out += weight * dist
    return out


def random_general_risk(grid, rng) -> RiskMap:
    n = grid.n_cells
    return RiskMap(
        grid,
        p_occupied=rng.uniform(0, 1, n),
        p_detect_given_threat=rng.uniform(0, 1, n),
        p_detect_given_clear=rng.uniform(0, 0.3, n),
        p_kill_given_detect=rng.uniform(0, 1, n),
    )


def random_walk(grid, start, length, rng) -> list[int]:
    """A walk of at most ``length`` cells that ends at its first visit of its last cell (a
    flyable path: the UAV arrives there), revisiting other cells freely."""
    cells = [start]
    for _ in range(length - 1):
        nb = grid.neighbors[cells[-1]]
        cells.append(int(rng.choice(nb[nb >= 0])))
    while (i := cells.index(cells[-1])) != len(cells) - 1:
        cells = cells[: i + 1] if i > 0 else cells[:-1]  # back at the start: one step less
    return cells


SEC7 = RiskMap.from_kill_probability(SquareGrid(2, 3), [[0, 0.1, 0], [0, 0.2, 0]])
UPPER, LOWER = [0, 1, 2], [0, 4, 2]  # through P(S) = 0.1 and through 0.2
