"""A mission scenario: grid, risk map, origin, target, team size, time limit and map events.

Save / load and the named-scenario registry live in :mod:`uavthreat_env.scenarios`
(``save_scenario``, ``load_scenario``, ``make_scenario``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from .grid import Grid
from .risk import RiskMap
from .validation import check_cell_ids, check_count, check_name, check_probability

__all__ = ["Scenario", "MapEvent", "ScenarioError", "EndpointCells"]


class ScenarioError(ValueError):
    """A scenario argument or file that is not consistent; the message says what to fix."""


def _as_tuple(name: str, value: object, what: str) -> tuple:
    """``value`` (a list, tuple or other non-text, non-mapping iterable) as a tuple."""
    bad = ScenarioError(f"{name}={value!r} is not a sequence: give a tuple of {what}.")
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, Iterable):
        raise bad
    try:
        return tuple(value)
    except TypeError:  # e.g. a 0-d numpy array
        raise bad from None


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
        if self.step is not None:
            check_count("MapEvent step", self.step, 0, "give a step count >= 0", ScenarioError)
        if self.cell is not None:
            self.risk.grid.check_cell("MapEvent cell", self.cell)
        check_count("MapEvent uav", self.uav, 0, "give a UAV index >= 0", ScenarioError)


class EndpointCells:
    """``origin_cell`` and ``target_cell``: the flat ids of ``origin`` and ``target`` (row, col)
    on ``grid``, for a mission value that has those three fields (:class:`Scenario`, the web
    page's mission)."""

    grid: Grid
    origin: tuple[int, int]
    target: tuple[int, int]

    @property
    def origin_cell(self) -> int:
        return self.grid.index(*self.origin)

    @property
    def target_cell(self) -> int:
        return self.grid.index(*self.target)


@dataclass(frozen=True, eq=False)
class Scenario(EndpointCells):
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
        o, t = self.grid.endpoints(self.origin, self.target, error=ScenarioError)
        object.__setattr__(self, "origin", self.grid.row_col(o))
        object.__setattr__(self, "target", self.grid.row_col(t))
        check_count("n_uavs", self.n_uavs, 1, "give the team size", ScenarioError)
        if self.time_limit is not None:
            check_count(
                "time_limit",
                self.time_limit,
                1,
                "give None or the mission time limit in steps (>= 1)",
                ScenarioError,
            )
        check_name("name", self.name, error=ScenarioError)
        events = _as_tuple("events", self.events, "MapEvent objects")
        for k, ev in enumerate(events):
            if not isinstance(ev, MapEvent):
                raise ScenarioError(f"events[{k}]={ev!r} is not a MapEvent.")
            if ev.risk.grid != self.grid:
                raise ScenarioError(
                    f"events[{k}] has a map on {ev.risk.grid!r}, not on the scenario grid."
                )
        object.__setattr__(self, "events", events)
        speed = check_probability(
            "threat_speed",
            self.threat_speed,
            hint="give the probability in [0, 1] that a threat moves each step (0 = static)",
            error=ScenarioError,
        )
        object.__setattr__(self, "threat_speed", speed)
        n = self.grid.n_cells
        patrols = tuple(
            tuple(check_cell_ids(f"patrols[{k}]", route, n, error=ScenarioError).tolist())
            for k, route in enumerate(
                _as_tuple("patrols", self.patrols, "routes (sequences of flat cell ids)")
            )
        )
        nb = self.grid.neighbors if patrols else None
        for k, route in enumerate(patrols):
            if len(route) < 1:
                raise ScenarioError(f"patrols[{k}] is empty: give at least one cell.")
            for a, b in zip(route, route[1:] + route[:1], strict=True):
                if len(route) > 1 and a != b and b not in nb[a]:
                    raise ScenarioError(
                        f"patrols[{k}] moves from cell {a} to {b}, which are not adjacent."
                    )
        object.__setattr__(self, "patrols", patrols)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again)."""
        from dataclasses import replace

        return replace(self, **changes)
