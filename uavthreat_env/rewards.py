"""Distances and potentials of the ``progress`` reward term (see :mod:`uavthreat_env.config`).

The progress term is potential-based shaping, ``gamma Phi(s') - Phi(s)`` with
``Phi = w (1 - D(cell) / D(origin))`` (0 in the origin, ``w`` in the target) and ``Phi = 0``
once the UAV is terminated. D is a distance to the target per cell, named by
``SimConfig.progress_potential``:

``"hops"``  moves to the target ignoring risk (:func:`hop_distance`), computed here.
``"risk"``  the planner's Bellman-Ford cost-to-go on the prior map (Eq. 7 weights, c = 0.05).
``"survival"`` the cost-to-go of the reference's route, the most probable arrival (Eq. 6; Eq. 7
            at c = 0.001 only breaks ties toward fewer moves), capped at the origin's, so that
            ``Phi`` lies in ``[0, w]``.

Why ``"survival"`` is capped: ``Phi = 0`` once terminated, so where ``Phi`` is negative a loss
*pays* the shaped reward ``-Phi`` at once. The total over an episode still telescopes, but PPO
finds the early loss before the arrival: with the uncapped cost-to-go at c = 0.001 (in nats, where
a threat cell costs a hundred times the origin's zero-risk route) PPO flew into the threats on
most seeds. Capped, a loss never pays, and a cell far from the route is merely flat.

Layering: ``uavthreat_env`` never imports ``planners``, so the core cannot compute the risk
distances itself. It keeps a registry of distance functions instead (:func:`register_distance`);
``baselines.training.vec_env`` (which may import planners) registers ``"risk"`` and ``"survival"``
on import. Asking for an
unregistered distance raises :class:`SimError` saying what to import. Potentials are cached per
scenario object (a distance costs more than an episode of steps on random maps).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .config import PROGRESS_POTENTIALS
from .errors import SimError
from .scenario import Scenario

__all__ = ["hop_distance", "register_distance", "progress_potential", "DistanceFn"]

#: A distance to the target per cell: ``fn(scenario) -> (n_cells,)`` float, inf if unreachable.
DistanceFn = Callable[[Scenario], NDArray[np.float64]]

_CACHE_SIZE = 512


def hop_distance(neighbors: NDArray[np.int64], target: int) -> NDArray[np.int64]:
    """Moves from every cell to ``target`` ignoring risk (breadth-first search), -1 if unreachable."""
    n = neighbors.shape[0]
    dist = np.full(n, -1, dtype=np.int64)
    dist[target] = 0
    frontier = np.array([target], dtype=np.int64)
    d = 0
    # the grids' neighbour relation is symmetric, so distances to the target are distances from it
    while frontier.size:
        d += 1
        nb = neighbors[frontier].reshape(-1)
        nb = np.unique(nb[nb >= 0])
        nb = nb[dist[nb] < 0]
        dist[nb] = d
        frontier = nb
    return dist


def _hops(scenario: Scenario) -> NDArray[np.float64]:
    d = hop_distance(scenario.grid.neighbors, scenario.target_cell).astype(np.float64)
    d[d < 0] = np.inf
    return d


class _Registry:
    """Distance functions by name, and the potentials computed from them (cached)."""

    def __init__(self) -> None:
        self.distances: dict[str, DistanceFn] = {"hops": _hops}
        # (id(scenario), name) -> (scenario, unit potential 1 - D / D(origin)); the scenario is
        # kept with its table, so an id reused after garbage collection misses
        self.cache: OrderedDict[tuple[int, str], tuple[Scenario, NDArray[np.float64]]] = (
            OrderedDict()
        )


_REGISTRY = _Registry()


def register_distance(name: str, fn: DistanceFn) -> None:
    """Register the distance ``fn(scenario) -> (n_cells,)`` of ``progress_potential=name``."""
    if name not in PROGRESS_POTENTIALS:
        raise SimError(
            f"name={name!r} is not a progress potential: use one of {PROGRESS_POTENTIALS}."
        )
    _REGISTRY.distances[name] = fn
    for key in [k for k in _REGISTRY.cache if k[1] == name]:
        del _REGISTRY.cache[key]


def progress_potential(scenario: Scenario, name: str, weight: float) -> NDArray[np.float64]:
    """``Phi`` per cell, ``weight (1 - D(cell) / D(origin))``, shape (n_cells,) (module doc).

    Unreachable cells take the largest finite distance (no reward for walking into a pocket).
    """
    fn = _REGISTRY.distances.get(name)
    if fn is None:
        raise SimError(
            f"progress_potential={name!r} has no distance registered: the risk cost-to-go comes "
            "from the planners; import baselines.training.vec_env (it registers it) or use 'hops'."
        )
    key = (id(scenario), name)
    entry = _REGISTRY.cache.get(key)
    if entry is not None and entry[0] is scenario:
        _REGISTRY.cache.move_to_end(key)
        unit = entry[1]
    else:
        d = np.array(fn(scenario), dtype=np.float64)
        finite = np.isfinite(d)
        d[~finite] = d[finite].max() if finite.any() else 1.0
        scale = max(float(d[scenario.origin_cell]), 1e-9)
        unit = 1.0 - d / scale
        _REGISTRY.cache[key] = (scenario, unit)
        if len(_REGISTRY.cache) > _CACHE_SIZE:
            _REGISTRY.cache.popitem(last=False)
    return weight * unit
