"""The clairvoyant ceiling (uavthreat.rlbench.ceiling): exact on enumerable maps, above the
reference on every v1 task, and the match-only threshold."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from baselines.agents import reference_policy
from planners import plan_path
from planners.path import NoPathError
from uavthreat.rlbench import get_suite
from uavthreat.rlbench.ceiling import (
    MATCH_ONLY_HEADROOM,
    ceiling_on_map,
    ceiling_on_task,
    is_match_only,
)
from uavthreat.rlbench.outputs import leaderboard_markdown, results_document
from uavthreat.rlbench.runs import baseline_factory, evaluate_on_task
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.config import SimConfig
from uavthreat_env.evaluation import exact_outcome

# 3 x 4, origin (0, 0), target (0, 3): two columns of uncertain threats every route crosses
GRID = SquareGrid(3, 4, connectivity=8)
P = np.zeros((3, 4))
P[:, 1] = [0.5, 0.7, 0.4]
P[:, 2] = [0.3, 0.6, 0.5]
UNCERTAIN = np.flatnonzero((P.reshape(-1) > 0) & (P.reshape(-1) < 1))
KILL = {"latent": (1.0, 0.0, 1.0), "noisy": (0.8, 0.1, 0.5)}  # P(D|E), P(D|~E), P(S|D)


def scenario(model: str, n_uavs: int) -> Scenario:
    pdt, pdc, psd = KILL[model]
    risk = RiskMap(GRID, P.reshape(-1), pdt, pdc, psd)
    return Scenario(GRID, risk, (0, 0), (0, 3), n_uavs=n_uavs, time_limit=12)


def exact_ceiling(model: str, n_uavs: int, k: int) -> tuple[float, float]:
    """Mean and variance over every presence configuration of the clairvoyant success: the
    project's planner on the true map, scored by the exact formula (exact_outcome)."""
    pdt, pdc, psd = KILL[model]
    p = P.reshape(-1)
    total = second = 0.0
    for bits in itertools.product((0, 1), repeat=UNCERTAIN.size):
        z = (p >= 1.0).astype(float)
        z[UNCERTAIN] = bits
        weight = float(np.prod(np.where(z[UNCERTAIN] > 0, p[UNCERTAIN], 1 - p[UNCERTAIN])))
        true_map = RiskMap(GRID, z, pdt, pdc, psd)  # the presence known: P(E) is 0 or 1
        try:
            path = plan_path(true_map, (0, 0), (0, 3), c=1e-3)
        except NoPathError:
            success = 0.0
        else:
            assert len(path.cells) - 1 <= 12
            success = float(exact_outcome(true_map, [path] * n_uavs)[k:].sum())
        total += weight * success
        second += weight * success**2
    return total, second - total**2


@pytest.mark.parametrize(
    ("model", "n_uavs", "k"), [("latent", 1, 1), ("noisy", 1, 1), ("noisy", 3, 2)]
)
def test_ceiling__equals_the_enumerated_exact_value(model, n_uavs, k):
    exact, var = exact_ceiling(model, n_uavs, k)
    assert 0.2 < exact < 0.99  # neither trivial nor certain: a wrong ceiling shows
    reward = {"reward": "at_least_k", "k": k} if n_uavs > 1 else {}
    config = SimConfig(n_uavs=n_uavs, observation="grid", **reward)
    episodes = 400
    seeds = np.random.SeedSequence(123).generate_state(episodes, dtype=np.uint32)
    refs, ceils = ceiling_on_map(scenario(model, n_uavs), config, reference_policy(), seeds, k)
    got = float(np.mean(ceils))
    assert abs(got - exact) < 4.0 * np.sqrt(var / episodes) + 1e-9, (got, exact)
    if model == "latent":  # a strict bound episode by episode
        assert all(c >= r for c, r in zip(ceils, refs, strict=True))


V1 = get_suite("v1")


@pytest.mark.parametrize("task", V1.tasks, ids=[t.name for t in V1.tasks])
def test_ceiling__at_least_the_reference_on_every_v1_task(task):
    got = ceiling_on_task(task, episodes_per_map=1)
    assert got["bound"] == "upper bound"
    assert got["violations"] == 0
    assert got["ceiling"]["mean"] >= got["reference"]["mean"]
    assert got["headroom"]["mean"] == pytest.approx(
        got["ceiling"]["mean"] - got["reference"]["mean"]
    )
    # the reference flown here is the protocol's: the same episodes, the same score
    one = dataclasses.replace(task, episodes_per_map=1)
    protocol = evaluate_on_task(one, baseline_factory("reference", 0), "grid", trajectory=False)
    assert got["reference"]["mean"] == pytest.approx(protocol["p_success"])


V2_SENSING = [get_suite("v2").task(n) for n in ("partial-sensing", "moving-sparse")]


@pytest.mark.parametrize("task", V2_SENSING, ids=[t.name for t in V2_SENSING])
def test_ceiling__bounds_the_reference_on_the_v2_sensing_tasks(task):
    # the first 12 test maps, one episode each: sensing changes the belief, never the truth the
    # clairvoyant plans on, so it stays an upper bound episode by episode
    few = dataclasses.replace(task, test_seeds=(task.test_seeds[0], task.test_seeds[0] + 12))
    got = ceiling_on_task(few, episodes_per_map=1)
    assert got["bound"] == "upper bound" and got["episodes"] == 12
    assert got["violations"] == 0
    assert got["ceiling"]["mean"] >= got["reference"]["mean"]
    one = dataclasses.replace(few, episodes_per_map=1)
    protocol = evaluate_on_task(one, baseline_factory("reference", 0), "grid", trajectory=False)
    assert got["reference"]["mean"] == pytest.approx(protocol["p_success"])


def test_ceiling__a_sensing_reference_on_a_band_stays_below_it():
    # a band of P(E) = 1/2 every route crosses: the reference reads it and crosses at a gap;
    # the clairvoyant knows the gaps from the start
    g = SquareGrid(7, 5)
    pe = np.zeros((7, 5))
    pe[3] = 0.5
    sc = Scenario(g, RiskMap.from_kill_probability(g, pe), (6, 2), (0, 2))
    config = SimConfig(
        observation="grid", sensor_radius=1, sensor_p_detect=0.9, sensor_p_false_alarm=0.1
    )
    policy = reference_policy()
    refs, ceils = ceiling_on_map(sc, config, policy, np.arange(60), 1)
    assert all(c >= r for r, c in zip(refs, ceils, strict=True))
    # the clairvoyant fails only where all 5 band cells hold a threat (1/32)
    assert np.mean(ceils) > 0.85 and np.mean(refs) > 0.6


def test_ceiling__match_only_threshold():
    assert MATCH_ONLY_HEADROOM == 0.02
    assert is_match_only(0.0) and is_match_only(0.0199)
    assert not is_match_only(0.02) and not is_match_only(0.3)


def _record(headroom: float) -> dict:
    ref = 0.5
    return {
        "reference": {"mean": ref, "ci": [ref, ref]},
        "ceiling": {"mean": ref + headroom, "ci": [ref, ref + 2 * headroom]},
        "headroom": {"mean": headroom, "ci": [0.0, 2 * headroom]},
        "match_only": is_match_only(headroom),
        "bound": "upper bound",
        "episodes": 40,
    }


def test_ceiling__match_only_in_results_and_leaderboard():
    smoke = get_suite("smoke")
    tiny, small = (t.name for t in smoke.tasks)
    ceilings = {tiny: _record(0.019), small: _record(0.021)}
    doc = results_document(smoke, {}, {}, ceilings)
    assert doc["tasks"][tiny]["match_only"] is True
    assert doc["tasks"][small]["match_only"] is False
    assert doc["tasks"][small]["ceiling"]["mean"] == pytest.approx(0.521)
    assert doc["tasks"][small]["ceiling_normalised"] == pytest.approx(0.521 / 0.5)
    board = leaderboard_markdown(
        smoke, doc, {"probability_of_improvement": {}, "reference_p_success": {}}, []
    )
    table, headroom = board.split("## Where learning can beat the planner")
    rows = {line.split(" | ")[0].strip("| "): line for line in table.splitlines() if "|" in line}
    assert "**match-only**" in rows[tiny] and "0.019" in rows[tiny]
    assert "**match-only**" not in rows[small] and "| no |" in rows[small]
    # the headroom table: the task with headroom only, and no learned agent flew it
    assert f"| {small} | 0.500 | - | 0.521 | - |" in headroom and f"| {tiny} |" not in headroom
