"""Argument checks shared by the planners: the map and the mission's end cells.

Generic checks (integers, reals, cell ids, probabilities) come from
:mod:`uavthreat_env.validation`; this module holds the planner-specific ones, so every
planner names a bad argument the same way.
"""

from __future__ import annotations

from uavthreat_env.risk import RiskMap, check_risk_map
from uavthreat_env.validation import check_int, check_real

__all__ = [
    "MAX_TEAM",
    "NoPathError",
    "check_risk",
    "check_endpoints",
    "check_n_uavs",
    "check_passable_target",
    "check_turn_penalty",
]

#: Largest team the planners accept: each UAV is one full plan, so a huge ``n_uavs`` is a
#: hang and a list that fills the memory, not a mission.
MAX_TEAM = 10_000


class NoPathError(ValueError):
    """No admissible path joins the origin and the target; the message says what to change."""


def check_n_uavs(n_uavs: object) -> int:
    """The team size ``n_uavs`` as an int in ``[1, MAX_TEAM]``, else a ValueError naming it."""
    return check_int(
        "n_uavs", n_uavs, lo=1, hi=MAX_TEAM, hint=f"give the team size, an int in [1, {MAX_TEAM}]"
    )


def check_risk(risk: object) -> RiskMap:
    """``risk`` if it is a :class:`~uavthreat_env.risk.RiskMap`, else a ValueError naming it."""
    return check_risk_map(risk, "risk", error=ValueError)


def check_passable_target(risk: RiskMap, target: int) -> int:
    """``target`` (a flat id) unless its P(S) = 1, which no UAV can enter (NoPathError)."""
    if risk.p_kill[target] >= 1.0:
        raise NoPathError(
            f"target {risk.grid.row_col(target)} has P(S) = 1, so no UAV can enter it: lower its "
            "kill probability or choose another target."
        )
    return target


def check_endpoints(
    risk: RiskMap, origin: object, target: object, *, passable_target: bool = True
) -> tuple[int, int]:
    """Flat ids ``(origin, target)`` of a mission: two different cells of the grid (§4).

    With ``passable_target`` (the default) a target of P(S) = 1 raises :class:`NoPathError`.
    """
    grid = risk.grid
    o = grid.cell_of("origin", origin)
    t = grid.cell_of("target", target)
    if o == t:
        raise ValueError(
            f"origin and target are the same cell {grid.row_col(o)}: give two different cells (§4)."
        )
    if passable_target:
        check_passable_target(risk, t)
    return o, t


def check_turn_penalty(turn_penalty: object) -> float:
    """The §9 cost of a 45° heading change [link-weight units]: a finite float >= 0."""
    return check_real(
        "turn_penalty",
        turn_penalty,
        lo=0.0,
        hint="give the cost of a 45° heading change in link-weight units, a finite float >= 0 "
        "(a negative penalty would reward zig-zags without bound)",
    )
