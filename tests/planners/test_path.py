"""Tests of planners.path: the Path a planner returns and path_from_cells."""

from __future__ import annotations

import pytest

import planners
from uavthreat_env import RiskMap, SquareGrid


def test_path_from_cells__refuses_a_walk_through_its_target_before_the_end():
    risk = RiskMap.from_kill_probability(SquareGrid(1, 4), 0.1)
    with pytest.raises(ValueError, match=r"enters its last cell 3 \(the target\) at position 3"):
        planners.path_from_cells(risk, [0, 1, 2, 3, 2, 3])


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"cells": [0.7, 1.9]}, "integer flat cell ids"),  # was truncated to [0, 1]
        ({"cells": [True, 2]}, "holds a bool"),
        ({"cells": [-1, 0]}, "negative id"),
        ({"cost": float("nan")}, r"cost=nan is not a number in \[0.0, inf\]"),
        ({"cost": True}, r"cost=True"),
        ({"survival": 5}, r"survival=5 is not a number in \[0.0, 1.0\]"),
        ({"length": -1.0}, r"length=-1.0 is not a finite number"),
    ],
)
def test_path__the_constructor_checks_its_fields(changes, match):
    fields = {"cells": [0, 1], "cost": 1.0, "survival": 0.5, "length": 1.0, **changes}
    with pytest.raises(ValueError, match=match):
        planners.Path(**fields)


@pytest.mark.parametrize(
    "call",
    [
        lambda r: planners.path_from_cells(r, [True, 2, 3]),
        lambda r: r.survival([True, 2]),
        lambda r: r.with_p_kill([True, 2], 0.5),
        lambda r: planners.DStarLite(r, 0, 3).update([True, 2], 0.5),
    ],
)
def test_cell_ids__a_bool_among_ints_is_not_cell_1(call):
    """numpy reads [True, 2] as int64 [1, 2]: the check looks at the entries."""
    risk = RiskMap.from_kill_probability(SquareGrid(1, 4), 0.1)
    with pytest.raises(ValueError, match="holds a bool"):
        call(risk)
