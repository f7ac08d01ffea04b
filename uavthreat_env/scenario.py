"""A mission scenario: grid, risk map, origin, target, team size, time limit and map events.

Save / load and the named-scenario registry live in :mod:`uavthreat_env.scenarios`
(``save_scenario``, ``load_scenario``, ``make_scenario``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .grid import Grid
from .risk import RiskMap

__all__ = ["Scenario", "MapEvent", "ScenarioError"]


class ScenarioError(ValueError):
    """A scenario argument or file that is not consistent; the message says what to fix."""


@dataclass(frozen=True, eq=False)
class MapEvent:
    """A scripted change of the map (the §8 dynamic examples, Figures 6.7 and 6.8).

    The event fires at the first step at which its trigger holds: ``step`` (the step count
    reaches it) or ``uav`` entering ``cell`` (a flat id). At the event the commanders' belief
    becomes ``risk`` and the truth of the cells whose distribution changed is redrawn from it.
    """

    risk: RiskMap
    step: int | None = None
    uav: int = 0
    cell: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.risk, RiskMap):
            raise ScenarioError(f"MapEvent risk={self.risk!r} is not a RiskMap.")
        if (self.step is None) == (self.cell is None):
            raise ScenarioError(
                "a MapEvent needs exactly one trigger: step=N (a step count) or cell=C "
                f"(UAV `uav` enters flat cell C); got step={self.step!r}, cell={self.cell!r}."
            )
        if self.step is not None and (
            not isinstance(self.step, (int, np.integer)) or self.step < 0
        ):
            raise ScenarioError(f"MapEvent step={self.step!r} must be an int >= 0.")
        if self.cell is not None:
            self.risk.grid.check_cell("MapEvent cell", self.cell)
        if not isinstance(self.uav, (int, np.integer)) or self.uav < 0:
            raise ScenarioError(f"MapEvent uav={self.uav!r} must be an int >= 0 (a UAV index).")


@dataclass(frozen=True, eq=False)
class Scenario:
    """A mission: region, threat map, origin and target cells, team size and time limit.

    Parameters
    ----------
    grid : Grid
    risk : RiskMap
        The prior threat map (built on ``grid``).
    origin, target : (row, col)
        0-based cells; the paper's 1-based (30, 30) is (29, 29) here.
    n_uavs : int
        Default team size.
    time_limit : int, optional
        Mission time limit in steps (the environment's default ``max_cycles``).
    name : str
    events : tuple of MapEvent
        Scripted map changes.
    threat_speed : float
        Probability that a present threat moves to a random neighbour each step (0 = static).
    patrols : tuple of tuple of int
        Patrol routes (flat cell ids, adjacent, cyclic); each is a threat unit that is always
        present and moves one cell along its route per step.
    """

    grid: Grid
    risk: RiskMap
    origin: tuple[int, int]
    target: tuple[int, int]
    n_uavs: int = 1
    time_limit: int | None = None
    name: str = "custom"
    events: tuple[MapEvent, ...] = field(default_factory=tuple)
    threat_speed: float = 0.0
    patrols: tuple[tuple[int, ...], ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not isinstance(self.grid, Grid):
            raise ScenarioError(f"grid={self.grid!r} is not a SquareGrid or HexGrid.")
        if not isinstance(self.risk, RiskMap):
            raise ScenarioError(f"risk={self.risk!r} is not a RiskMap.")
        if self.risk.grid != self.grid:
            raise ScenarioError(
                f"risk is built on {self.risk.grid!r}, not on the scenario's {self.grid!r}."
            )
        o = self.grid.cell_of("origin", self.origin)
        t = self.grid.cell_of("target", self.target)
        object.__setattr__(self, "origin", self.grid.row_col(o))
        object.__setattr__(self, "target", self.grid.row_col(t))
        if o == t:
            raise ScenarioError(
                f"origin and target are the same cell {self.origin}: give two different cells."
            )
        if (
            isinstance(self.n_uavs, bool)
            or not isinstance(self.n_uavs, (int, np.integer))
            or self.n_uavs < 1
        ):
            raise ScenarioError(f"n_uavs={self.n_uavs!r} must be an int >= 1.")
        if self.time_limit is not None and (
            isinstance(self.time_limit, bool)
            or not isinstance(self.time_limit, (int, np.integer))
            or self.time_limit < 1
        ):
            raise ScenarioError(
                f"time_limit={self.time_limit!r} must be None or an int >= 1 (steps)."
            )
        events = tuple(self.events)
        for k, ev in enumerate(events):
            if not isinstance(ev, MapEvent):
                raise ScenarioError(f"events[{k}]={ev!r} is not a MapEvent.")
            if ev.risk.grid != self.grid:
                raise ScenarioError(
                    f"events[{k}] has a map on {ev.risk.grid!r}, not on the scenario grid."
                )
        object.__setattr__(self, "events", events)
        speed = float(self.threat_speed)
        if not 0.0 <= speed <= 1.0:
            raise ScenarioError(
                f"threat_speed={self.threat_speed!r} must be a probability in [0, 1]."
            )
        object.__setattr__(self, "threat_speed", speed)
        patrols = tuple(tuple(int(c) for c in route) for route in self.patrols)
        nb = self.grid.neighbors if patrols else None
        for k, route in enumerate(patrols):
            if len(route) < 1:
                raise ScenarioError(f"patrols[{k}] is empty: give at least one cell.")
            for c in route:
                self.grid.check_cell(f"patrols[{k}] cell", c)
            for a, b in zip(route, route[1:] + route[:1], strict=True):
                if len(route) > 1 and a != b and b not in nb[a]:
                    raise ScenarioError(
                        f"patrols[{k}] moves from cell {a} to {b}, which are not adjacent."
                    )
        object.__setattr__(self, "patrols", patrols)

    @property
    def origin_cell(self) -> int:
        return self.grid.index(*self.origin)

    @property
    def target_cell(self) -> int:
        return self.grid.index(*self.target)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again)."""
        from dataclasses import replace

        return replace(self, **changes)
