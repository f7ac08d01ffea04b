"""Tests of planners.turns: which turns a UAV of turn radius r_min can fly (§6.2, Eq. 9-10)."""

from __future__ import annotations

import math

import pytest

import planners.refine
from planners.turns import (
    allowed_turns,
    check_length,
    check_max_turn,
    max_r_min,
    max_turn_for_r_min,
)
from uavthreat_env.grid import HexGrid, SquareGrid

SQ2, SQ3 = math.sqrt(2.0), math.sqrt(3.0)


@pytest.mark.parametrize("s", [1.0, 2.5])
def test_max_r_min__closed_forms(s):
    sq4, sq8, hx = SquareGrid(3, 2, 4, s), SquareGrid(2, 3, 8, s), HexGrid(2, 3, s)
    assert max_r_min(sq4) == pytest.approx(s / 2)
    assert max_r_min(sq8, max_turn=1) == pytest.approx((1 + SQ2) * s / 2)  # 45°
    assert max_r_min(sq8, max_turn=2) == pytest.approx(s / 2)  # 90° between edge moves
    assert max_r_min(sq8) == pytest.approx((SQ2 - 1) * s / 2)  # 135°
    assert max_r_min(hx, max_turn=1) == pytest.approx(SQ3 * s / 2)  # 60°
    assert max_r_min(hx) == pytest.approx(s / (2 * SQ3))  # 120°
    # The finer table: a 90° turn between two diagonal moves fits up to s / sqrt 2.
    table = allowed_turns(sq8, 0.6 * s)
    assert table[1, 3] and not table[0, 2] and table[0, 0] and not table[0, 4]


def test_max_turn_for_r_min__is_the_inverse_of_max_r_min():
    for g in (SquareGrid(2, 2, 4), SquareGrid(2, 2, 8), HexGrid(2, 2), SquareGrid(2, 3, 8, 3.0)):
        top = g.max_degree // 2 - 1
        for k in range(1, top + 1):
            r = max_r_min(g, k)
            assert max_turn_for_r_min(g, r) >= k
            assert max_turn_for_r_min(g, r * 1.0001) < k
        assert max_turn_for_r_min(g, max_r_min(g)) == top
        assert max_turn_for_r_min(g, 10 * g.cell_size) == 0
    assert [max_turn_for_r_min(HexGrid(2, 2), r) for r in (0.2, 0.5, 0.9)] == [2, 1, 0]


def test_refine_re_exports_the_turn_helpers():
    """``planners.refine`` keeps its public names; they are the one implementation in turns."""
    assert planners.refine.max_r_min is max_r_min
    assert planners.refine.allowed_turns is allowed_turns
    assert planners.refine.max_turn_for_r_min is max_turn_for_r_min


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "big", None, True])
def test_check_length__refuses_what_is_not_a_positive_length(bad):
    with pytest.raises(ValueError, match="r_min="):
        check_length("r_min", bad)


@pytest.mark.parametrize("bad", [0, 4, 1.0, True, "1"])
def test_check_max_turn__refuses_what_is_not_a_turn_of_the_grid(bad):
    with pytest.raises(ValueError, match="max_turn="):
        check_max_turn(SquareGrid(2, 2, 8), bad)
    assert check_max_turn(SquareGrid(2, 2, 8), None) == 3
