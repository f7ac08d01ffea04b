"""Shared helpers of the scenario tests: field-by-field equality of two scenarios."""

from __future__ import annotations

import numpy as np

from uavthreat_env import RiskMap, Scenario

RISK_FIELDS = (
    "p_occupied",
    "p_detect_given_threat",
    "p_detect_given_clear",
    "p_kill_given_detect",
)


def scenarios_equal(a: Scenario, b: Scenario) -> bool:
    def risk_eq(x: RiskMap, y: RiskMap) -> bool:
        return x.grid == y.grid and all(
            np.array_equal(getattr(x, f), getattr(y, f)) for f in RISK_FIELDS
        )

    return (
        a.grid == b.grid
        and risk_eq(a.risk, b.risk)
        and (a.origin, a.target, a.n_uavs, a.time_limit, a.name)
        == (b.origin, b.target, b.n_uavs, b.time_limit, b.name)
        and a.threat_speed == b.threat_speed
        and a.patrols == b.patrols
        and len(a.events) == len(b.events)
        and all(
            (e.step, e.uav, e.cell) == (f.step, f.uav, f.cell) and risk_eq(e.risk, f.risk)
            for e, f in zip(a.events, b.events, strict=True)
        )
    )
