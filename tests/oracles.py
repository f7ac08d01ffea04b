"""Independent oracles for the tests: networkx graphs built from cell geometry alone.

Adjacency here comes from the distance between cell centres (not from the grids' offset
tables), so a wrong neighbour table in the code under test cannot agree with the oracle.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np

from uavthreat_env.grid import Grid


def geometric_adjacency(grid: Grid) -> list[tuple[int, int]]:
    """All ordered pairs of adjacent cells, from centre distances."""
    ctr = grid.centers
    s = grid.cell_size
    if grid.kind == "hex":
        limit = s * 1.01
    elif getattr(grid, "connectivity", 8) == 4:
        limit = s * 1.01
    else:
        limit = s * math.sqrt(2.0) * 1.01
    d = np.hypot(ctr[:, None, 0] - ctr[None, :, 0], ctr[:, None, 1] - ctr[None, :, 1])
    i, j = np.nonzero((d > 0) & (d <= limit))
    return list(zip(i.tolist(), j.tolist(), strict=True))


def risk_digraph(grid: Grid, weights: np.ndarray) -> nx.DiGraph:
    """The §5.1 digraph: a link i -> j of weight weights[j] for adjacent cells, inf links dropped."""
    g = nx.DiGraph()
    g.add_nodes_from(range(grid.n_cells))
    for i, j in geometric_adjacency(grid):
        if np.isfinite(weights[j]):
            g.add_edge(i, j, weight=float(weights[j]))
    return g


def oracle_cost(grid: Grid, weights: np.ndarray, origin: int, target: int) -> float:
    """Least path cost from origin to target, inf when unreachable."""
    g = risk_digraph(grid, weights)
    try:
        return float(nx.dijkstra_path_length(g, origin, target, weight="weight"))
    except nx.NetworkXNoPath:
        return math.inf


def oracle_cost_to_go(grid: Grid, weights: np.ndarray, target: int) -> np.ndarray:
    """Least cost from every cell to target (inf when unreachable)."""
    g = risk_digraph(grid, weights).reverse(copy=True)
    lengths = nx.single_source_dijkstra_path_length(g, target, weight="weight")
    out = np.full(grid.n_cells, np.inf)
    for k, v in lengths.items():
        out[k] = v
    return out
