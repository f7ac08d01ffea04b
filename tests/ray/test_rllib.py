"""Tests of baselines.training.rllib_engine: the RLlib env wrapper, a short PPO training, the predict adapter."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import torch

import uavthreat_env
from baselines.training.rllib_engine import (
    FlatObservation,
    RLlibPolicy,
    RLlibTrainConfig,
    flat_observation,
    make_rllib_env,
    train_rllib,
)
from uavthreat_env.evaluation import MissionReport, evaluate_policy

# An open 5 x 5 map with one mild threat area: 2 UAVs learn to fly to the target within a few
# thousand steps, while a random policy rarely gets there in 12 steps.
EASY = RLlibTrainConfig(
    scenario="random-areas",
    scenario_kwargs={"rows": 5, "cols": 5, "k": 1, "p_max": 0.3, "seed": 0},
    n_uavs=2,
    max_cycles=12,
    timesteps=5000,
    train_batch_size=1000,
    minibatch_size=250,
    lr=1e-3,
    num_env_runners=1,
    seed=0,
)
TRAIN_SECONDS = 240  # [s] upper bound of the training loop, whatever the machine's load


def env_kwargs(cfg: RLlibTrainConfig) -> dict:
    return {k: v for k, v in cfg.env_kwargs().items() if v is not None}


class RandomLegal:
    """A uniformly random legal move (the baseline the trained policy must beat)."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def predict(self, observation):
        return int(self.rng.choice(np.flatnonzero(observation["action_mask"])))


# ---------------------------------------------------------------------- environment
def test_rllib__flat_observation():
    obs = {
        "observation": np.arange(6, dtype=np.float32).reshape(2, 3),
        "action_mask": np.array([1, 0, 1], np.int8),
    }
    np.testing.assert_array_equal(flat_observation(obs), [0, 1, 2, 3, 4, 5, 1, 0, 1])
    assert flat_observation(obs).dtype == np.float32
    with pytest.raises(ValueError, match="'action_mask'"):
        flat_observation({"observation": obs["observation"]})


def test_rllib__env_wrapper_episodes_end_when_no_uav_flies():
    env = make_rllib_env(env_kwargs(EASY))
    space = env.observation_space["uav_0"]
    par = uavthreat_env.parallel_env(**env_kwargs(EASY))
    assert space.shape == (int(np.prod(par.observation_space("uav_0")["observation"].shape)) + 8,)
    rng = np.random.default_rng(0)
    for episode in range(30):
        obs, _ = env.reset(seed=episode)
        assert set(obs) == {"uav_0", "uav_1"} and all(space.contains(o) for o in obs.values())
        for _ in range(EASY.sim.max_cycles + 1):
            actions = {a: int(rng.integers(8)) for a in env.par_env.agents}
            obs, rew, term, trunc, infos = env.step(actions)
            assert all(space.contains(o) for o in obs.values())
            for agent, r in rew.items():  # the core's reward terms reach RLlib's infos
                terms = {t: v for t, v in infos[agent].items() if t.startswith("reward_")}
                assert terms["reward_step_cost"] in (
                    0.0,
                    -EASY.sim.reward_weights["step_cost"],
                )  # 0: lost at the origin
                assert sum(terms.values()) == pytest.approx(r)
            done = term["__all__"] or trunc["__all__"]
            assert done == (not env.par_env.agents)  # ends exactly when no UAV is left
            assert not (term["__all__"] and trunc["__all__"])
            if done:
                break
        assert done, "an episode must end within max_cycles steps"
    # the wrapper is the same env underneath: the same seed gives the same first observation
    o1, _ = FlatObservation(par).reset(seed=3)
    o2, _ = env.reset(seed=3)
    np.testing.assert_array_equal(o1["uav_0"], o2["uav_0"])


def test_rllib__config_errors():
    with pytest.raises(ValueError, match="num_env_runners=-1"):
        RLlibTrainConfig(num_env_runners=-1)
    with pytest.raises(ValueError, match="minibatch_size=500"):
        RLlibTrainConfig(train_batch_size=100, minibatch_size=500)
    with pytest.raises(ValueError, match="timesteps=0"):
        RLlibTrainConfig(timesteps=0)
    with pytest.raises(ValueError, match="lr=-1"):
        RLlibTrainConfig(lr=-1)
    with pytest.raises(ValueError, match="not an RLlib RLModule"):
        RLlibPolicy(object())


# ------------------------------------------------------------------------- training
@pytest.fixture(scope="module")
def trained(ray_local, tmp_path_factory):
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("rllib")
    t0 = time.perf_counter()
    result = train_rllib(EASY, out_dir=out, max_seconds=TRAIN_SECONDS)
    elapsed = time.perf_counter() - t0
    yield result, out, elapsed
    result.algo.stop()


def test_rllib__short_training_beats_random(trained):
    result, _, elapsed = trained
    steps = [row["agent_steps"] for row in result.history]
    assert steps == sorted(steps) and steps[0] >= EASY.train_batch_size
    assert steps[-1] >= EASY.timesteps or result.history[-1]["seconds"] >= TRAIN_SECONDS
    assert elapsed < TRAIN_SECONDS + 120  # bounded: the loop stops by itself
    kw = env_kwargs(EASY)
    scenario = kw.pop("scenario")
    report = evaluate_policy(scenario, result.policy, 200, seed=1, progress=False, **kw)
    baseline = evaluate_policy(scenario, RandomLegal(), 200, seed=1, progress=False, **kw)
    assert isinstance(report, MissionReport) and report.episodes == 200
    # the trained policy is clearly better than random moves: disjoint 95% intervals
    assert report.interval(1)[0] > baseline.interval(1)[1], (
        report.distribution,
        baseline.distribution,
    )


def test_rllib__predict_adapter(trained):
    result, _, _ = trained
    policy = result.policy
    env = uavthreat_env.parallel_env(**env_kwargs(EASY))
    obs, _ = env.reset(seed=5)
    o = obs["uav_0"]
    logits = policy._logits(flat_observation(o))
    action, state = policy.predict(o, deterministic=True)
    assert state is None and isinstance(action, int)
    legal = np.flatnonzero(o["action_mask"])
    assert action == legal[np.argmax(logits[legal])]
    # masking: forbid the preferred move and the adapter takes the next best legal one
    masked = {"observation": o["observation"], "action_mask": o["action_mask"].copy()}
    masked["action_mask"][action] = 0
    second, _ = policy.predict(masked)
    assert second != action and masked["action_mask"][second] == 1
    # stochastic predictions draw from the softmax of the logits, legal moves only
    draws = [policy.predict(o, deterministic=False)[0] for _ in range(200)]
    assert set(draws) <= set(legal.tolist())
    # unmasked, the adapter is the plain argmax of the module
    raw = RLlibPolicy(policy.module, mask_actions=False)
    assert raw.predict(o)[0] == int(np.argmax(logits))


def test_rllib__checkpoint_round_trip(trained):
    result, out, _ = trained
    assert result.checkpoint is not None
    loaded = RLlibPolicy.from_checkpoint(result.checkpoint)
    env = uavthreat_env.parallel_env(**env_kwargs(EASY))
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        for o in obs.values():
            flat = flat_observation(o)
            np.testing.assert_allclose(loaded._logits(flat), result.policy._logits(flat), rtol=1e-6)
    with pytest.raises(ValueError, match="has no module 'shared'"):
        RLlibPolicy.from_checkpoint(out)


def test_rllib__train_cli_engine_rllib(ray_local, tmp_path, capsys):
    from uavthreat.cli.parser import main

    torch.set_num_threads(1)
    out = tmp_path / "run"
    argv = ["train", "--engine", "rllib", "--scenario", "tiny", "--n-uavs", "1", "--seed", "3"]
    argv += ["--timesteps", "200", "--num-env-runners", "0", "--eval-episodes", "20"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    assert ray_local.is_initialized()  # an instance it did not start is left running
    summary = json.loads((out / "rllib_eval.json").read_text())
    assert summary["engine"] == "rllib" and summary["evaluation"]["episodes"] == 20
    assert summary["agent_steps"] >= 200
    config = json.loads((out / "rllib_config.json").read_text())
    assert config["scenario"] == "tiny" and config["sim"]["n_uavs"] == 1 and config["seed"] == 3
    assert config["sim"]["max_cycles"] is None  # the scenario's time limit
    assert (out / "rllib_log.csv").read_text().startswith("iteration,agent_steps")
    assert RLlibPolicy.from_checkpoint(summary["checkpoint"]).predict(
        uavthreat_env.parallel_env(scenario="tiny", observation="local", local_size=7).reset(
            seed=0
        )[0]["uav_0"]
    )[0] in range(8)
    assert "P(>=1)" in capsys.readouterr().out
    # the RLlib engine trains PPO only
    assert main([*argv, "--algo", "dqn", "--out", str(tmp_path / "dqn")]) == 2
    assert "--engine rllib" in capsys.readouterr().err
