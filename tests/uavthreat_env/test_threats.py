"""Tests of threat motion, belief propagation and report fusion (uavthreat_env.threats)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env import SquareGrid
from uavthreat_env.threats import fuse_report, move_threats, propagate_belief, reading_posterior


def _tables(grid):
    nb = grid.neighbors
    deg = (nb >= 0).sum(axis=1).astype(np.int64)
    valid = np.full_like(nb, -1)
    for c in range(grid.n_cells):
        v = nb[c][nb[c] >= 0]
        valid[c, : len(v)] = v
    return np.ascontiguousarray(valid), deg


@settings(max_examples=examples(20), deadline=None)
@given(
    b=st.floats(0.0, 1.0),
    y=st.booleans(),
    pd=st.floats(0.55, 0.99),
    pfa=st.floats(0.01, 0.45),
)
def test_threats__fused_report_is_bayes_rule(b, y, pd, pfa):
    """Eq. 1 with the reading's posterior under prior 1/2 is exactly Bayes' rule."""
    present = np.array([True])

    class FixedRng:  # reading y with certainty: u = 0 reads 1 (u < rate), u = 1 reads 0
        def random(self, shape):
            return np.zeros(shape) if y else np.ones(shape)

    post = fuse_report(np.array([b]), present, pd, pfa, FixedRng())[0]
    like1, like0 = (pd, pfa) if y else (1 - pd, 1 - pfa)
    expected = b * like1 / (b * like1 + (1 - b) * like0)
    assert post == pytest.approx(expected, abs=1e-9)


def test_threats__reading_posterior_and_known_cells():
    np.testing.assert_allclose(reading_posterior(np.array([True, False]), 0.9, 0.1), [0.9, 0.1])
    rng = np.random.default_rng(0)
    out = fuse_report(
        np.array([0.3, 0.3]), np.array([True, True]), 0.9, 0.1, rng, known=np.array([True, False])
    )
    assert out[0] == pytest.approx(0.3)  # a known cell is not changed by the report


def test_threats__certain_reading_against_certain_belief_follows_the_reading():
    class ReadsOne:
        def random(self, shape):
            return np.zeros(shape)

    # pfa = 0 makes a reading of 1 certain; the belief 0 said "no threat": the truth wins
    out = fuse_report(np.array([0.0, 0.4]), np.array([True, True]), 0.9, 0.0, ReadsOne())
    np.testing.assert_allclose(out, [1.0, 1.0])


@settings(max_examples=examples(15), deadline=None)
@given(speed=st.floats(0.0, 1.0), seed=st.integers(0, 10_000))
def test_threats__units_move_to_neighbours_and_are_conserved(speed, seed):
    g = SquareGrid(4, 4)
    valid, deg = _tables(g)
    rng = np.random.default_rng(seed)
    truth = (rng.random((3, g.n_cells)) < 0.3).astype(np.int16)
    before = truth.copy()
    rs = rng.integers(1, 2**62, size=4).astype(np.uint64)
    move_threats(
        np.ones(3, dtype=bool), truth, valid, deg, speed, np.zeros(g.n_cells, dtype=np.int16), rs
    )
    np.testing.assert_array_equal(truth.sum(axis=1), before.sum(axis=1))
    if speed == 0.0:
        np.testing.assert_array_equal(truth, before)
    # every unit is within one move of where a unit was
    reach = before.astype(bool)
    for b in range(3):
        near = reach[b].copy()
        for c in np.flatnonzero(reach[b]):
            near[valid[c, : deg[c]]] = True
        assert not (truth[b].astype(bool) & ~near).any()


def test_threats__propagation_is_identity_without_motion_and_stays_a_probability():
    g = SquareGrid(3, 4)
    valid, deg = _tables(g)
    b = np.random.default_rng(0).random((2, g.n_cells))
    b0 = b.copy()
    rows = np.arange(2, dtype=np.int64)
    propagate_belief(np.ones(2, dtype=bool), b, rows, valid, deg, 0.0, np.zeros(g.n_cells))
    np.testing.assert_allclose(b, b0)
    propagate_belief(np.ones(2, dtype=bool), b, rows, valid, deg, 0.7, np.zeros(g.n_cells))
    assert ((b >= 0) & (b <= 1)).all() and not np.allclose(b, b0)


def _propagated(b, valid, deg, speed):
    """b'_j = 1 - prod_i (1 - b_i T_ij) of one belief row, in numpy (the module doc's formula)."""
    out = np.empty_like(b)
    for j in range(b.size):
        keep = 1.0 - b[j] * (1.0 - speed) if deg[j] > 0 else 1.0 - b[j]
        for i in valid[j, : deg[j]]:
            keep *= 1.0 - b[i] * speed / deg[i]
        out[j] = min(max(1.0 - keep, 0.0), 1.0)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_threats__equal_rows_take_the_result_of_the_first_bit_for_bit(seed):
    # rows equal to the last one pushed through copy its result; any other row, or one equal
    # but for its last cell, or one of an episode that does not step, is its own
    rng = np.random.default_rng(seed)
    g = SquareGrid(4, 5)
    valid, deg = _tables(g)
    base = rng.random(g.n_cells)
    last_cell = base.copy()
    last_cell[-1] = 1.0 - last_cell[-1]
    kinds = [base, base, last_cell, base, rng.random(g.n_cells), base, base]
    b = np.array(kinds)
    stepped = np.ones(len(kinds), dtype=bool)
    stepped[5] = False
    want = [_propagated(r, valid, deg, 0.4) if s else r for r, s in zip(b, stepped, strict=True)]
    rows = rng.permutation(len(kinds)).astype(np.int64)  # episode e flies belief row rows[e]
    got = b.copy()
    propagate_belief(stepped[rows], got, rows, valid, deg, 0.4, np.zeros(g.n_cells))
    for r in range(len(kinds)):
        assert (got[r] == want[r]).all(), r
