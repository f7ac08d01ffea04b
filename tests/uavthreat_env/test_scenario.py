"""Tests of uavthreat_env.scenario: argument checks of Scenario and MapEvent."""

from __future__ import annotations

import numpy as np
import pytest

from uavthreat_env import GridError, MapEvent, RiskMap, Scenario, ScenarioError, SquareGrid

GRID = SquareGrid(3, 3)
RISK = RiskMap.from_kill_probability(GRID, 0.1)


def make(**kwargs) -> Scenario:
    return Scenario(GRID, RISK, (0, 0), (2, 2), **kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"threat_speed": True}, "threat_speed=True is not a real number"),
        ({"threat_speed": None}, "threat_speed=None is not a real number"),
        ({"threat_speed": "0.5"}, "threat_speed='0.5' is not a real number"),
        ({"threat_speed": 1.5}, "threat_speed=1.5 is out of range"),
        ({"threat_speed": float("nan")}, "threat_speed=nan is not finite"),
        ({"threat_speed": 0.2 + 0j}, "threat_speed=.* is not a real number"),
        ({"patrols": ((0, 1.0),)}, r"patrols\[0\] has entries of type float64"),
        ({"patrols": ((0, 1), (4, 5.5))}, r"patrols\[1\] has entries of type float64"),
        ({"patrols": ((0, 9),)}, r"patrols\[0\] has cell id 9 outside \[0, 9\)"),
        ({"patrols": ((0, 2),)}, "not adjacent"),
        ({"patrols": ((),)}, r"patrols\[0\] is empty"),
        ({"n_uavs": 2.0}, "n_uavs=2.0 is not an integer"),
        ({"n_uavs": True}, "n_uavs=True is not an integer"),
        ({"n_uavs": 0}, "n_uavs=0 is out of range"),
        ({"time_limit": 0}, "time_limit=0 is out of range"),
        ({"time_limit": 5.0}, "time_limit=5.0 is not an integer"),
    ],
)
def test_scenario__bad_arguments_raise_scenario_error(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        make(**kwargs)


def test_scenario__valid_arguments_are_normalised():
    sc = make(threat_speed=np.float32(0.25), patrols=[np.array([0, 1, 4, 3])], n_uavs=np.int64(2))
    assert sc.threat_speed == 0.25 and isinstance(sc.threat_speed, float)
    assert sc.patrols == ((0, 1, 4, 3),)
    assert all(type(c) is int for c in sc.patrols[0])
    assert make(threat_speed=1).threat_speed == 1.0


def test_scenario__same_origin_and_target_is_refused():
    with pytest.raises(ScenarioError, match="same cell"):
        Scenario(GRID, RISK, (1, 1), 4)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"step": True}, "MapEvent step=True is not an integer"),
        ({"step": 2.0}, "MapEvent step=2.0 is not an integer"),
        ({"step": -1}, "MapEvent step=-1 is out of range"),
        ({"step": 1, "uav": True}, "MapEvent uav=True is not an integer"),
        ({"step": 1, "uav": -2}, "MapEvent uav=-2 is out of range"),
        ({}, "exactly one trigger"),
    ],
)
def test_map_event__bad_arguments_raise_scenario_error(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        MapEvent(RISK, **kwargs)


def test_map_event__cell_is_checked_by_the_grid():
    with pytest.raises(GridError, match="MapEvent cell=3.0 is not a flat cell id"):
        MapEvent(RISK, cell=3.0)
    with pytest.raises(GridError, match="MapEvent cell=9 is outside"):
        MapEvent(RISK, cell=9)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"name": "a\nb"}, "control characters"),
        ({"name": "\x1b]0;pwned\x07"}, "control characters"),
        ({"name": 5}, "not a string"),
        ({"time_limit": 10**30}, "time_limit"),
        ({"n_uavs": 2**31}, "n_uavs"),
    ],
)
def test_scenario__names_and_counts_out_of_reach_are_refused(kwargs, match):
    grid = SquareGrid(3, 3)
    risk = RiskMap.from_kill_probability(grid, 0.1)
    with pytest.raises(ScenarioError, match=match):
        Scenario(grid, risk, (0, 0), (2, 2), **kwargs)
    assert Scenario(grid, risk, (0, 0), (2, 2), name="§8 map, 3 UAVs").name == "§8 map, 3 UAVs"


def test_scenario__event_step_out_of_reach_is_refused():
    grid = SquareGrid(3, 3)
    risk = RiskMap.from_kill_probability(grid, 0.1)
    with pytest.raises(ScenarioError, match="MapEvent step"):
        MapEvent(risk, step=10**30)
