"""What the reference policy reads from the ``"grid"`` observation, and the belief it plans on.

:func:`parse_grid_observation` decodes one agent's observation (belief P(S), own cell, target,
heading under turn-limited kinematics, the number of moves); :func:`grid_of` finds the grid it
was made on; :class:`LazyRisk` is the belief to replan on, built only as far as the planners
need it; :func:`agent_order` is the §7 planning order of the agents; :func:`predict_by_batch`
is SB3's ``predict`` on one agent's or a team's observation dicts by a batch actor.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavthreat_env.grid import Grid, HexGrid, SquareGrid
from uavthreat_env.observations import GRID_CHANNELS
from uavthreat_env.risk import RiskMap

__all__ = [
    "GridObservation",
    "parse_grid_observation",
    "grid_of",
    "LazyRisk",
    "as_risk",
    "agent_order",
    "predict_by_batch",
]

_AGENT_INDEX = re.compile(r"(\d+)$")


class GridObservation(NamedTuple):
    """One agent's ``"grid"`` observation, decoded."""

    belief: NDArray[np.float32]  # (rows, cols) P(S)
    own: int  # flat cell id of the UAV
    target: int  # flat cell id of the target
    heading: int | None  # direction index under turn-limited kinematics, else None
    n_moves: int | None  # moves of the grid (the action mask's size), None if no mask


def parse_grid_observation(agent: Any, observation: object) -> GridObservation:
    """Decode one agent's ``"grid"`` observation (a dict with ``observation`` and
    ``action_mask``, or the image alone); ``ValueError`` naming the agent otherwise."""
    mask = None
    heading = None
    if isinstance(observation, Mapping):
        if "observation" not in observation:
            raise ValueError(
                f"observation of {agent!r} is a dict without an 'observation' entry: give the "
                "environment's observation dict (or the ParallelEnv's {agent: observation})."
            )
        mask = observation.get("action_mask")
        observation = observation["observation"]
    image = np.asarray(observation)
    n_ch = len(GRID_CHANNELS)
    if image.ndim == 3 and image.shape[0] - n_ch in (1, 5, 7, 9):
        image = image[:-1]  # the agent-identity channel comes last (observations module doc)
    if image.ndim == 3 and image.shape[0] in (n_ch + 4, n_ch + 6, n_ch + 8):
        # turn-limited: D one-hot heading planes follow, and the mask has 3 relative actions
        planes = image[n_ch:].reshape(image.shape[0] - n_ch, -1)[:, 0]
        heading = int(np.argmax(planes))
        mask = np.zeros(image.shape[0] - n_ch)  # the grid has D moves
        image = image[:n_ch]
    if image.ndim != 3 or image.shape[0] != n_ch:
        raise ValueError(
            f"observation of {agent!r} has shape {image.shape}: ReferencePolicy needs the "
            f"{len(GRID_CHANNELS)}-channel map of observation='grid' "
            f"({', '.join(GRID_CHANNELS)}); build the environment with observation='grid'."
        )
    own = np.flatnonzero(image[1].reshape(-1) > 0.5)
    target = np.flatnonzero(image[3].reshape(-1) > 0.5)
    if own.size != 1 or target.size != 1:
        raise ValueError(
            f"observation of {agent!r} marks {own.size} own cell(s) and {target.size} target "
            "cell(s): a 'grid' observation marks exactly one of each."
        )
    belief = image[0]
    if not np.all((belief >= 0.0) & (belief <= 1.0)):
        raise ValueError(
            f"observation of {agent!r} has belief values outside [0, 1]: channel 0 is P(S)."
        )
    n_moves = None if mask is None else int(np.asarray(mask).size)
    return GridObservation(belief, int(own[0]), int(target[0]), heading, n_moves)


def grid_of(
    shape: tuple[int, int], n_moves: int | None, bound: Grid | None, known: Grid | None
) -> Grid:
    """The grid of a ``shape`` map with ``n_moves`` moves: ``bound`` (the grid of the
    environment flown, which must match), else ``known`` if it matches, else the grid kind
    the number of moves implies (8: square-8, 4: square-4, 6: hex)."""
    rows, cols = shape
    if bound is not None:
        if bound.shape != (rows, cols) or (n_moves is not None and n_moves != bound.max_degree):
            raise ValueError(
                f"observation is a {rows}x{cols} map with {n_moves} moves but grid={bound!r}: "
                "give the environment's grid (or bind the policy to the environment flown)."
            )
        return bound
    if known is not None and known.shape == (rows, cols) and n_moves in (None, known.max_degree):
        return known
    if n_moves == 8 or n_moves is None:
        return SquareGrid(rows, cols, connectivity=8)
    if n_moves == 4:
        return SquareGrid(rows, cols, connectivity=4)
    if n_moves == 6:
        return HexGrid(rows, cols)
    raise ValueError(f"action_mask has {n_moves} entries: a grid has 4, 6 or 8 moves; pass grid=.")


class LazyRisk:
    """The belief to replan on, made only as far as the planners need it: the P(S) of the
    cells that changed since the previous belief (``changed``, all the replanners read after a
    report), the whole P(S) as float64 (``p_kill``, e.g. for a replanner that holds another
    map) and the RiskMap (a new replanner, the heading-aware planner, disjoint paths); on
    1000x1000 converting the belief takes a few ms and building the map about as much as a
    cold plan_path."""

    def __init__(
        self,
        grid: Grid,
        belief: NDArray,
        build: Callable[[], RiskMap],
        changed: NDArray[np.int64] | None = None,
        base_version: int = -1,
    ) -> None:
        self.grid = grid
        self._belief = belief
        self._build = build
        self._risk: RiskMap | None = None
        self._p_kill: NDArray[np.float64] | None = None
        #: cells whose P(S) differs from the belief of version ``base_version``
        self.changed = changed
        self.base_version = base_version

    @property
    def p_kill(self) -> NDArray[np.float64]:
        if self._p_kill is None:
            self._p_kill = np.asarray(self._belief, dtype=np.float64).reshape(-1)
        return self._p_kill

    def p_kill_of(self, cells: NDArray[np.int64]) -> NDArray[np.float64]:
        """P(S) of some cells (float64), without converting the whole belief."""
        return np.asarray(self._belief.reshape(-1)[cells], dtype=np.float64)

    @property
    def risk(self) -> RiskMap:
        if self._risk is None:
            self._risk = self._build()
        return self._risk

    @property
    def model(self) -> str | None:
        return self.risk.model


def as_risk(risk: RiskMap | LazyRisk) -> RiskMap:
    """The RiskMap of ``risk`` (built now if it is a :class:`LazyRisk`)."""
    return risk.risk if isinstance(risk, LazyRisk) else risk


def agent_order(names: list[Any]) -> list[Any]:
    """Agents in the order of their index (``uav_0, uav_1, ...``): the §7 planning order."""

    def key(a: Any) -> tuple[int, int, str]:
        m = _AGENT_INDEX.search(str(a))
        return (0, int(m.group(1)), str(a)) if m else (1, 0, str(a))

    return sorted(names, key=key)


def predict_by_batch(
    observation: Mapping[Any, Any],
    act_batch: Callable[[NDArray, NDArray[np.bool_] | None], NDArray],
    masks: bool | None,
) -> tuple[Any, None]:
    """SB3's ``predict`` return ``(actions, None)`` for one agent's observation dict (an int) or
    a team's ``{agent: dict}`` (``{agent: int}``), by one call of ``act_batch(obs, masks)`` on
    the stacked (N, *obs) observations and (N, A) ``"action_mask"``s: read when ``masks`` is
    True, when every agent has one if None, never if False."""
    single = "observation" in observation
    obs_dict = {"_": observation} if single else observation
    agents = list(obs_dict)
    obs = np.stack([np.asarray(obs_dict[a]["observation"]) for a in agents])
    stacked = None
    if masks or (masks is None and all("action_mask" in obs_dict[a] for a in agents)):
        stacked = np.stack([np.asarray(obs_dict[a]["action_mask"], dtype=bool) for a in agents])
    actions = act_batch(obs, stacked)
    out = {a: int(x) for a, x in zip(agents, actions, strict=True)}
    return (out["_"] if single else out), None


def changed_cells(held: NDArray | None, belief: NDArray) -> NDArray[np.int64] | None:
    """Flat cells where ``belief`` differs from the ``held`` one (None: not comparable cell by
    cell, or no belief held)."""
    if held is None or held.shape != belief.shape or held.dtype != belief.dtype:
        return None
    return np.flatnonzero(belief != held)
