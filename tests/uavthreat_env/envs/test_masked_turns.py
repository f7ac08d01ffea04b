"""``masked_turns="replace"`` (turn-limited kinematics): a masked relative move is replaced by a
legal one (straight, else left, else right; not into a dead end if another legal move is not)
and flagged ``info["invalid_move"]``, instead of
losing the UAV (``"crash"``, the simulator's rule and the default). With it PettingZoo's
``max_cycles_test``, which flies unmasked random actions, passes; the same rule in every env."""

from __future__ import annotations

import functools
import types

import numpy as np
import pytest
from pettingzoo.test import max_cycles_test

from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv
from uavthreat_env.envs.pettingzoo_env import env as aec_env
from uavthreat_env.envs.pettingzoo_env import parallel_env

LEFT, STRAIGHT, RIGHT = 0, 1, 2
TL = {"kinematics": "turn-limited", "initial_heading": 0}  # heading east


def top_row(n_uavs: int = 1) -> Scenario:
    """A 3 x 6 open map; the UAVs start in the corner of row 0 heading east, where a right turn
    (direction 7, to row -1) leaves the map: masked."""
    g = SquareGrid(3, 6)
    return Scenario(g, RiskMap.from_kill_probability(g, 0.0), (0, 0), (0, 5), n_uavs=n_uavs)


def open_map() -> Scenario:
    g = SquareGrid(5, 6)
    return Scenario(g, RiskMap.from_kill_probability(g, 0.0), (4, 0), (0, 5), n_uavs=3)


@pytest.mark.parametrize("scenario", ["paper", "open"])
def test_masked_turns__pettingzoo_max_cycles_test_passes(scenario):
    """(On "tiny" the test fails whatever the turn rule: a UAV that cannot hover meets the
    map's 0.6 band two cells from the origin and is neutralised before the 4th cycle, and the
    test expects most agents alive then.)"""
    sc = open_map() if scenario == "open" else scenario
    kw = {"scenario": sc, "kinematics": "turn-limited", "masked_turns": "replace"}
    for seed in range(8):  # the test samples unmasked actions from the action spaces
        mod = types.SimpleNamespace(
            parallel_env=seeded(functools.partial(parallel_env, **kw), seed),
            env=seeded(functools.partial(aec_env, **kw), seed),
        )
        max_cycles_test(mod)


def seeded(make, seed: int):
    """``make`` whose envs' action spaces are seeded (their samples are the test's actions)."""

    def made(**kw):
        e = make(**kw)
        for i, agent in enumerate(e.possible_agents):
            e.action_space(agent).seed(seed * 100 + i)
        return e

    return made


def test_masked_turns__parallel_env_replaces_or_crashes():
    for mode, crashed in (("crash", True), ("replace", False)):
        e = parallel_env(scenario=top_row(2), masked_turns=mode, **TL)
        obs, _ = e.reset(seed=0)
        assert obs["uav_0"]["action_mask"].tolist() == [1, 1, 0]
        _, _, term, _, info = e.step({"uav_0": RIGHT, "uav_1": STRAIGHT})
        assert info["uav_0"]["crashed"] is crashed and term["uav_0"] is crashed
        assert info["uav_0"]["invalid_move"] and not info["uav_1"]["invalid_move"]
        if mode == "replace":  # flew straight on, as uav_1 did
            assert e.sim.position[0].tolist() == [1, 1] and e.agents == ["uav_0", "uav_1"]


def test_masked_turns__gymnasium_envs_and_vector_env():
    single = UAVThreatEnv(scenario=top_row(), masked_turns="replace", **TL)
    single.reset(seed=0)
    *_, term, _, info = single.step(RIGHT)
    assert not term and info["invalid_move"] and not info["crashed"]
    vec = UAVThreatVectorEnv(2, scenario=top_row(), masked_turns="replace", **TL)
    vec.reset(seed=0)
    _, _, term, _, info = vec.step(np.array([RIGHT, LEFT]))
    assert not term.any() and info["invalid_move"].tolist() == [True, False]
    assert vec.sim.position[:, 0].tolist() == [1, 7]  # straight on to (0, 1); left to (1, 1)
    crash = UAVThreatVectorEnv(2, scenario=top_row(), **TL)
    crash.reset(seed=0)
    assert crash.step(np.array([RIGHT, LEFT]))[2].tolist() == [True, False]


def test_masked_turns__torchrl_env():
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

    for mode, lost in (("crash", True), ("replace", False)):
        e = UAVThreatTorchRLEnv(top_row(2), 1, masked_turns=mode, **TL)
        td = e.reset()
        td["uav", "action"] = torch.tensor([[RIGHT, STRAIGHT]])
        nxt = e.step(td)["next"]
        assert bool(nxt["uav", "done"][0, 0, 0]) is lost and bool(e.sim.crashed[0, 0]) is lost


def test_masked_turns__free_kinematics_and_bad_values():
    e = parallel_env(scenario=top_row(), masked_turns="replace")  # free: masked moves stay
    e.reset(seed=0)
    _, _, _, _, info = e.step({"uav_0": 4})  # west: off the map
    assert info["uav_0"]["invalid_move"] and e.sim.position[0, 0] == 0
    for make in (parallel_env, UAVThreatEnv):
        with pytest.raises(ValueError, match="masked_turns='hover'"):
            make(scenario=top_row(), masked_turns="hover", **TL)


def test_masked_turns__torchrl_random_policy_that_ignores_the_mask():
    """TorchRL's RandomPolicy (a Collector with policy=None) samples unmasked actions: with
    "crash" every masked one loses its UAV; with "replace" only those whose every legal move
    also loses it (a two-move trap: the one legal move enters a dead end)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from torchrl.collectors import Collector

    from uavthreat_env.envs.torchrl_env import UAVThreatTorchRLEnv

    lost_after_masked = {}
    for mode in ("crash", "replace"):
        env = UAVThreatTorchRLEnv(
            open_map(), 4, observation="local", seed=0, masked_turns=mode, **TL
        )
        torch.manual_seed(0)
        collector = Collector(env, None, frames_per_batch=400, total_frames=400)
        data = next(iter(collector))
        collector.shutdown()
        flying = data["uav", "mask"]
        taken = data["uav", "action_mask"].gather(-1, data["uav", "action"][..., None])[..., 0]
        masked = flying & ~taken
        nxt = data["next", "uav"]
        lost = nxt["terminated"][..., 0] & (nxt["reward"][..., 0] == 0)  # no risk: crashed
        assert masked.sum() > 50  # the policy ignores the mask
        lost_after_masked[mode] = int((masked & lost).sum()) / int(masked.sum())
    assert lost_after_masked["crash"] == 1.0
    assert lost_after_masked["replace"] < 0.1


def test_masked_turns__the_replacement_avoids_a_dead_end():
    """At (0, 4) heading east on 3 x 6, right is masked; straight on enters (0, 5) heading east,
    a dead end (every move from there leaves the map): the replacement turns left instead."""
    g = SquareGrid(3, 6)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.0), (0, 4), (2, 0))
    e = parallel_env(scenario=sc, masked_turns="replace", **TL)
    obs, _ = e.reset(seed=0)
    assert obs["uav_0"]["action_mask"].tolist() == [1, 1, 0]
    _, _, term, _, info = e.step({"uav_0": RIGHT})
    assert not term["uav_0"] and info["uav_0"]["invalid_move"]
    assert g.row_col(int(e.sim.position[0, 0])) == (1, 5)
    crash = parallel_env(scenario=sc, **TL)  # straight on, as a policy might: lost there
    crash.reset(seed=0)
    assert crash.step({"uav_0": STRAIGHT})[4]["uav_0"]["crashed"]
