"""The closed-loop mission's references: the adaptive ReferencePolicy beats its open-loop plan."""

from __future__ import annotations

import numpy as np
import pytest

import uavthreat_env
from baselines.reference import ReferencePolicy
from uavthreat.experiments.closed_loop_study import (
    OPEN_LOOP,
    mean_arrivals,
    open_loop_exact,
    reference_reports,
    seed_summary,
)
from uavthreat_env.evaluation import MissionReport
from uavthreat_env.report import wilson_interval
from uavthreat_env.scenarios import make_scenario


def _fly(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    while env.agents:
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        obs, *_ = env.step(actions)
    return env


def test_closed_loop__reference_replans_on_a_loss_and_keeps_waiting_plans():
    env = uavthreat_env.parallel_env(scenario="closed-loop", observation="grid")
    policy = ReferencePolicy(strategy="same", env=env)
    sc = make_scenario("closed-loop")
    g_cell = sc.grid.index(8, 13)
    gate_b = {sc.grid.index(8, 1), sc.grid.index(7, 1)}
    seen = {"lost": 0, "clear": 0}
    for seed in range(40):
        _fly(env, policy, seed)
        start = policy.initial_paths
        # every UAV was planned once at the start through the uncertain gate, and a UAV
        # waiting to take off kept that plan (no restart of the episode)
        assert all(g_cell in p for p in start.values())
        sim = env.sim
        lost_in_g = bool(sim.neutralised[0, 0]) and int(sim.position[0, 0]) == g_cell
        if lost_in_g:
            seen["lost"] += 1
            assert policy.replans and policy.replans[0]["step"] == 7
            # the teammates turned away from G: UAV 1 arrived or was lost in gate B
            assert all(g_cell not in policy.flown[a] for a in ("uav_1", "uav_2"))
            assert int(sim.position[0, 2]) != g_cell
            assert sim.arrived[0, 1] or int(sim.position[0, 1]) in gate_b
        else:
            seen["clear"] += 1
            assert not policy.replans
            assert sim.arrived[0].all()
    assert seen["lost"] > 5 and seen["clear"] > 5


def test_closed_loop__open_loop_reference_matches_its_exact_outcome():
    exact = open_loop_exact(strategy="same")
    np.testing.assert_allclose(exact.distribution, [0.4, 0.0, 0.0, 0.6], atol=1e-12)
    reports = reference_reports(episodes=400, seed=5, strategy="same")
    open_loop = reports["open-loop"]
    for k in range(4):
        lo, hi = wilson_interval(int(open_loop.counts[k]), 400, 0.999)
        assert lo <= exact.distribution[k] <= hi
    # the adaptive reference is measurably better (expected arrivals, non-overlapping 95% CIs)
    m_ad, lo_ad, _ = mean_arrivals(reports["adaptive"])
    m_ol, _, hi_ol = mean_arrivals(open_loop)
    assert hi_ol < lo_ad and m_ad - m_ol > 0.3


def test_closed_loop__open_loop_option_turns_the_evidence_off():
    env = uavthreat_env.parallel_env(scenario="closed-loop", **OPEN_LOOP)
    assert env.sim.loss_evidence is False and env.sim.launch_interval == 4


def test_closed_loop__mean_arrivals_and_seed_summary():
    rep = MissionReport(np.array([0.25, 0.25, 0.5]), episodes=4, counts=np.array([1, 1, 2]))
    mean, lo, hi = mean_arrivals(rep)
    # values 0, 1, 2, 2: mean 1.25, sample variance 0.9167
    assert mean == pytest.approx(1.25)
    assert hi - mean == pytest.approx(1.959964 * np.sqrt(0.9166667 / 4), rel=1e-5)
    assert mean - lo == pytest.approx(hi - mean)
    s = seed_summary([1.0, 2.0, 3.0])
    assert s["mean"] == 2.0 and s["worst"] == 1.0
    assert s["high"] - 2.0 == pytest.approx(4.303 * 1.0 / np.sqrt(3))
    with pytest.raises(ValueError, match="values is empty"):
        seed_summary([])
