"""The batched policy play (uavthreat_env.batch_evaluation) against the PettingZoo path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavthreat_env.batch_evaluation import evaluate_policy_batched, has_batch_actions
from uavthreat_env.config import SimConfig
from uavthreat_env.evaluation import EvaluationError, evaluate_policy
from uavthreat_env.sim import resolve_scenario


class TowardTarget:
    """A deterministic rule on the ``local`` observation: the legal move of least P(S) minus
    its progress toward the target (so some UAVs arrive and some are lost); both interfaces."""

    def __init__(self, local_size: int = 7) -> None:
        self.k = local_size

    def _choose(self, obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
        k, c = self.k, self.k // 2
        window = obs[:, : k * k].reshape(-1, k, k)
        # the eight neighbours of the centre, in the square-8 direction order of the grid
        from uavthreat_env.grid import SquareGrid

        deltas = SquareGrid(3, 3, connectivity=8).neighbors[4]
        rows, cols = np.divmod(deltas, 3)
        risk = window[:, c + rows - 1, c + cols - 1] - 1e-3 * np.arange(len(deltas))
        risk = np.where(mask, risk, np.inf)
        drift = obs[:, k * k : k * k + 2]
        step = np.stack([rows - 1, cols - 1], axis=1)
        score = risk - drift @ step.T
        return np.where(mask.any(axis=1), score.argmin(axis=1), 0).astype(np.int64)

    def act_batch(self, observations, masks):
        return self._choose(np.asarray(observations), np.asarray(masks, dtype=bool))

    def predict(self, observation, deterministic=True):
        obs = np.asarray(observation["observation"])[None]
        mask = np.asarray(observation["action_mask"], dtype=bool)[None]
        return int(self._choose(obs, mask)[0]), None


class UniformLegal:
    """Uniformly random legal moves (batch interface only)."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def act_batch(self, observations, masks):
        masks = np.asarray(masks, dtype=bool)
        u = self.rng.random(masks.shape) * masks
        return np.where(masks.any(axis=1), u.argmax(axis=1), 0).astype(np.int64)

    def predict(self, observation, deterministic=True):
        return int(self.act_batch(None, np.asarray(observation["action_mask"])[None])[0]), None


CASES = {
    "static 15x15": ("random-areas", {"rows": 15, "cols": 15, "seed": 3}, {"max_cycles": 60}),
    "moving threats, reports": (
        "random-areas",
        {"rows": 12, "cols": 12, "seed": 4},
        {"max_cycles": 48, "threat_speed": 0.2, "report_every": 5},
    ),
    "turn-limited": (
        "random-areas",
        {"rows": 12, "cols": 12, "seed": 5},
        {"max_cycles": 48, "kinematics": "turn-limited"},
    ),
    "closed-loop team": ("closed-loop", {"seed": 1}, {"n_uavs": 3, "reward": "at_least_k", "k": 2}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_batch_evaluation__batch_of_one_is_evaluate_policy(case):
    """batch_size=1 flies the very episodes of evaluate_policy: the same report."""
    name, params, options = CASES[case]
    sc = resolve_scenario(name, **params)
    cfg = SimConfig(**options, observation="local")
    policy = TowardTarget()
    if options.get("kinematics") == "turn-limited":  # three relative actions: any rule will do
        policy = FirstOfThree()
    a = evaluate_policy(sc, policy, 12, seed=11, config=cfg)
    b = evaluate_policy_batched(sc, policy, 12, seed=11, config=cfg, batch_size=1)
    assert b.counts.tolist() == a.counts.tolist()
    assert b.mean_flight_time == a.mean_flight_time
    assert math.isclose(b.mean_exposure, a.mean_exposure, rel_tol=1e-12, abs_tol=1e-12)


class FirstOfThree(TowardTarget):
    """Straight when legal, else the first legal relative action."""

    def _choose(self, obs, mask):
        order = np.array([1, 0, 2])
        legal = mask[:, order]
        return np.where(legal.any(axis=1), order[legal.argmax(axis=1)], 0).astype(np.int64)


def test_batch_evaluation__whole_batches_draw_from_the_same_distribution():
    """Many episodes in one simulator: the same P(arrive) and flight time within intervals."""
    sc = resolve_scenario("random-areas", rows=8, cols=8, k=3, seed=2)
    cfg = SimConfig(max_cycles=32, observation="local")
    a = evaluate_policy(sc, UniformLegal(0), 300, seed=5, config=cfg)
    b = evaluate_policy_batched(sc, UniformLegal(1), 3000, seed=5, config=cfg)
    assert b.chunk_size == 3000
    pa, pb = a.p_at_least(1), b.p_at_least(1)
    se = math.sqrt(pa * (1 - pa) / 300 + pb * (1 - pb) / 3000)
    assert pb > 0 and abs(pa - pb) < 4 * se + 1e-9
    assert abs(a.mean_flight_time - b.mean_flight_time) < 0.1 * a.mean_flight_time


def test_batch_evaluation__same_seed_same_report_and_batches_of_any_size():
    sc = resolve_scenario("tiny")
    cfg = SimConfig(observation="local")
    one = evaluate_policy_batched(sc, UniformLegal(3), 50, seed=9, config=cfg, batch_size=16)
    two = evaluate_policy_batched(sc, UniformLegal(3), 50, seed=9, config=cfg, batch_size=16)
    assert one.counts.tolist() == two.counts.tolist() and one.episodes == 50
    assert one.chunk_size == 16 and one.method == "policy-batched"


def test_batch_evaluation__refuses_what_is_not_a_batch_policy():
    sc = resolve_scenario("tiny")

    class PredictOnly:
        def predict(self, observation):
            return 0

    class WrongShape:
        def act_batch(self, observations, masks):
            return np.zeros(len(observations) + 1, dtype=np.int64)

    class OutOfRange:
        def act_batch(self, observations, masks):
            return np.full(len(observations), 99)

    assert not has_batch_actions(PredictOnly()) and has_batch_actions(UniformLegal(0))
    with pytest.raises(EvaluationError, match="no act_batch"):
        evaluate_policy_batched(sc, PredictOnly(), 2, seed=0)
    with pytest.raises(EvaluationError, match="one integer action per row"):
        evaluate_policy_batched(sc, WrongShape(), 2, seed=0)
    with pytest.raises(EvaluationError, match="action 99"):
        evaluate_policy_batched(sc, OutOfRange(), 2, seed=0)
