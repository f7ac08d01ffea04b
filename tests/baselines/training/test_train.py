"""Training, save / load / evaluate round trip and CLI errors of ``uavthreat train`` / ``evaluate``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from baselines.agent_evaluation import evaluate_agent, evaluation_maps
from baselines.agents import RandomPolicy, SB3Policy, load_agent
from baselines.training.train_config import TrainConfig
from baselines.training.trainer import train
from uavthreat.cli.parser import main
from uavthreat_env.evaluation import MissionReport
from uavthreat_env.report import combine_reports

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One short PPO run on ``tiny`` (about 10-20 s), shared by the tests of this module.

    Deterministic given the seed (one torch thread, seeded env). tiny is a hard-exploration
    map (a random walk arrives in 0.2 % of the episodes): with 30k steps, seed 2 without the
    exposure cost finds the detour (seed 0 did before the agent-identity input); other seeds
    or the exposure cost need longer runs.
    """
    out = tmp_path_factory.mktemp("tiny_run")
    code = main(
        [
            "train",
            "--engine",
            "sb3",
            "--algo",
            "ppo",
            "--scenario",
            "tiny",
            "--timesteps",
            "30000",
            "--seed",
            "2",
            "--exposure-cost",
            "0",
            "--eval-every",
            "15000",
            "--eval-episodes",
            "60",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    return out


def test_train__success_rises_clearly_above_random(tiny_run):
    model, config = load_agent(tiny_run / "model.zip")
    agent = evaluate_agent(SB3Policy(model), config, 100, seed=7)
    rand = evaluate_agent(RandomPolicy(0), config, 100, seed=7)
    # the intervals do not overlap: the agent is clearly better than random moves
    assert agent.interval(1)[0] > rand.interval(1)[1]
    assert agent.p_at_least(1) >= 0.8


def test_train__writes_the_run(tiny_run):
    for name in ("config.json", "model.zip", "model.json", "progress.csv", "learning_curve.png"):
        assert (tiny_run / name).is_file(), name
    ckpts = sorted((tiny_run / "checkpoints").glob("*.zip"))
    assert len(ckpts) == 2 and all(p.name.startswith("model_") for p in ckpts)
    assert all(p.with_suffix(".json").is_file() for p in ckpts)  # each with its record
    rows = (tiny_run / "progress.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,") and len(rows) == 3  # header + 2 evaluations
    assert (tiny_run / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    cfg = json.loads((tiny_run / "config.json").read_text())
    assert cfg["algo"] == "ppo" and cfg["scenario"] == "tiny" and cfg["timesteps"] == 30000


def test_train__evaluate_json_round_trip(tiny_run, capsys):
    code = main(["evaluate", "--model", str(tiny_run / "model.zip"), "--episodes", "40", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)  # exactly one JSON object
    assert set(out) == {"model", "reference", "random"}
    for entry in out.values():
        assert {"p_at_least_1", "p_all", "mean_steps", "episodes"} <= set(entry)
        assert entry["episodes"] == 40
    assert out["reference"]["p_at_least_1"] == 1.0  # tiny's detour has zero risk
    assert out["model"]["p_at_least_1"] > out["random"]["p_at_least_1"]
    # the saved model acts as the trained one did
    model, config = load_agent(tiny_run)
    again = evaluate_agent(SB3Policy(model), config, 40, seed=0)
    assert again.p_at_least(1) == out["model"]["p_at_least_1"]


def test_train__evaluate_prints_a_table(tiny_run, capsys):
    assert main(["evaluate", "--model", str(tiny_run / "model.zip"), "--episodes", "5"]) == 0
    text = capsys.readouterr().out
    assert "model" in text and "reference" in text and "random" in text


@pytest.mark.parametrize(
    "argv, match",
    [
        (["train", "--algo", "a2c", "--out", "x"], "invalid choice"),
        (["train", "--timesteps", "0", "--out", "x"], "not >= 1"),
        (["train", "--train-seeds", "5:1", "--out", "x"], "LO:HI"),
        (["train", "--observation", "pixels", "--out", "x"], "invalid choice"),
        (["train", "--scenario", "tiny"], "--out"),
        (["evaluate"], "--model"),
        (["evaluate", "--model", "m.zip", "--episodes", "-3"], "not >= 1"),
    ],
)
def test_train__cli_argument_errors(argv, match, capsys):
    assert main(argv) == 2
    assert match in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, match",
    [
        (["train", "--scenario", "nowhere", "--out", "{tmp}"], "unknown"),
        (["train", "--n-uavs", "2", "--k", "3", "--out", "{tmp}"], "k=3 exceeds"),
        (
            ["train", "--scenario", "random-areas", "--train-seeds", "0:10", "--out", "{tmp}"],
            "give both",
        ),
        (
            [
                "train",
                "--scenario",
                "random-areas",
                "--train-seeds",
                "0:10",
                "--eval-seeds",
                "5:20",
                "--out",
                "{tmp}",
            ],
            "overlap",
        ),
        (["train", "--hp", "momentum=0.9", "--out", "{tmp}"], "momentum"),
        (["evaluate", "--model", "{tmp}/none.zip"], "is not a file"),
    ],
)
def test_train__value_errors(argv, match, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    assert match in capsys.readouterr().err


def test_train__evaluate_needs_config(tmp_path, capsys):
    (tmp_path / "model.zip").write_bytes(b"not a zip")
    assert main(["evaluate", "--model", str(tmp_path / "model.zip")]) == 2
    assert "config.json" in capsys.readouterr().err


def test_train__maskable_ppo_and_dqn_run(tmp_path):
    for algo in ("maskable-ppo", "dqn"):
        cfg = TrainConfig(
            algo=algo,
            scenario="tiny",
            n_uavs=2,
            reward="at_least_k",
            timesteps=600,
            eval_every=600,
            eval_episodes=3,
            hyperparameters={"learning_starts": 100} if algo == "dqn" else {},
        )
        res = train(cfg, tmp_path / algo)
        assert (tmp_path / algo / "model.zip").is_file()
        assert res.log and res.log[-1]["episodes"] == 3
        model, loaded = load_agent(tmp_path / algo / "model.zip")
        assert type(model).__name__ == {"maskable-ppo": "MaskablePPO", "dqn": "DQN"}[algo]
        assert loaded == cfg


def test_train__grid_observation_uses_a_cnn():
    cfg = TrainConfig(
        scenario="tiny", observation="grid", timesteps=64, eval_every=64, eval_episodes=2
    )
    res = train(cfg)
    assert type(res.model.policy.features_extractor).__name__ == "GridCNN"


def test_train__held_out_maps_are_spread_and_pooled():
    cfg = TrainConfig(scenario="random-areas", train_seeds=(0, 100), eval_seeds=(1000, 1003))
    assert evaluation_maps(cfg, 7) == [(1000, 3), (1001, 2), (1002, 2)]
    a = MissionReport(np.array([0.5, 0.5]), episodes=2, counts=[1, 1], mean_flight_time=4.0)
    b = MissionReport(np.array([0.0, 1.0]), episodes=6, counts=[0, 6], mean_flight_time=8.0)
    pooled = combine_reports([a, b])
    assert pooled.episodes == 8 and pooled.p_at_least(1) == 7 / 8
    assert pooled.mean_flight_time == pytest.approx(7.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"algo": "sac"}, "algo"),
        ({"observation": "pixels"}, "observation"),
        ({"reward": "best"}, "reward"),
        ({"timesteps": 0}, "timesteps"),
        ({"seed": -2}, "seed"),
        ({"train_seeds": (0, 5), "eval_seeds": (3, 9)}, "overlap"),
    ],
)
def test_train__config_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig(**kwargs)


def test_train__benchmark_rl_writes_table_and_figure(tiny_run, tmp_path, capsys):
    out = tmp_path / "bench"
    argv = ["benchmark-rl", "--model", str(tiny_run), "--name", "tiny-ppo", "--episodes", "4"]
    argv += ["--batches", "2", "--eval-seeds", "2000000:2000002", "--out", str(out)]
    assert main(argv) == 0
    table = (out / "benchmark_rl.md").read_text()
    assert table == capsys.readouterr().out
    rows = json.loads((out / "benchmark_rl.json").read_text())
    missions = {r["mission"] for r in rows}
    assert len(missions) == 2 and any(m.startswith("paper") for m in missions)
    assert {r["policy"] for r in rows} == {
        "random",
        "reference (Bellman-Ford)",
        "tiny-ppo",
        "tiny-ppo (sampled)",
    }
    ref = [r for r in rows if r["policy"].startswith("reference")]
    assert all(r["vs reference"] == 1.0 or r["P(>=1)"] == 0.0 for r in ref)
    assert (out / "benchmark_rl.png").read_bytes()[:4] == b"\x89PNG"


def test_train__benchmark_rl_errors(tiny_run, tmp_path, capsys):
    assert main(["benchmark-rl", "--out", str(tmp_path)]) == 2
    assert "no --model" in capsys.readouterr().err
    argv = ["benchmark-rl", "--model", str(tiny_run), "--name", "a", "--name", "b"]
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert "one name per model" in capsys.readouterr().err


def test_train__sampled_evaluation_is_reproducible(tiny_run):
    model, config = load_agent(tiny_run)
    a = evaluate_agent(SB3Policy(model, deterministic=False, seed=3), config, 20, seed=1)
    b = evaluate_agent(SB3Policy(model, deterministic=False, seed=3), config, 20, seed=1)
    np.testing.assert_array_equal(a.counts, b.counts)
    assert a.mean_flight_time == b.mean_flight_time
    # the policy's setting wins over evaluate_policy's deterministic=True keyword
    pol = SB3Policy(model, deterministic=False, seed=0)
    obs = {
        "observation": np.zeros(7 * 7 + 2 + 1, dtype=np.float32),
        "action_mask": np.ones(8, np.int8),
    }
    acts = {pol.predict(obs, deterministic=True)[0] for _ in range(50)}
    assert len(acts) > 1


# config.json as `uavthreat train` wrote it before the SimConfig (version 1: flat fields)
OLD_CONFIG_JSON = """{
  "format": "uavthreat-train-config",
  "version": 1,
  "algo": "ppo",
  "scenario": "tiny",
  "scenario_kwargs": {},
  "n_uavs": 2,
  "observation": "local",
  "local_size": 5,
  "reward": "at_least_k",
  "k": 2,
  "step_cost": 0.01,
  "progress_reward": 0.25,
  "progress": "risk",
  "exposure_cost": 0.5,
  "max_cycles": 40,
  "timesteps": 30000,
  "seed": 0,
  "n_episodes": 16,
  "train_seeds": null,
  "eval_seeds": null,
  "eval_every": 15000,
  "eval_episodes": 100,
  "checkpoint_every": null,
  "eval_deterministic": true,
  "hyperparameters": {"gamma": 0.98}
}"""


def test_train__old_config_json_still_loads(tiny_run, tmp_path):
    cfg = TrainConfig.from_dict(json.loads(OLD_CONFIG_JSON))
    sim = cfg.sim
    assert (sim.n_uavs, sim.observation, sim.local_size, sim.reward, sim.k) == (
        2,
        "local",
        5,
        "at_least_k",
        2,
    )
    assert sim.reward_weights == {
        "arrival": 1.0,
        "step_cost": 0.01,
        "progress": 0.25,
        "exposure": 0.5,
    }
    assert sim.progress_potential == "risk" and sim.max_cycles == 40
    # one name per setting: the flat names are not read any more
    for flat in ("n_uavs", "step_cost", "progress", "exposure_cost"):
        assert not hasattr(cfg, flat)
    # the training env gets the learner's discount
    assert cfg.train_sim().gamma == 0.98
    # version 2 round-trips through JSON
    again = TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg and cfg.to_dict()["version"] == 2
    # a saved run with an old config.json loads as a whole
    run = tmp_path / "old_run"
    run.mkdir()
    (run / "model.zip").write_bytes((tiny_run / "model.zip").read_bytes())
    old = json.loads(OLD_CONFIG_JSON)
    old.update(n_uavs=1, reward="individual", k=1, local_size=7)  # as the tiny run
    (run / "config.json").write_text(json.dumps(old))
    model, config = load_agent(run)
    assert config.sim.n_uavs == 1 and config.sim.reward_weights["progress"] == 0.25
    assert evaluate_agent(SB3Policy(model), config, 5, seed=0).episodes == 5


@pytest.mark.parametrize(
    "data, match",
    [
        ([1, 2], "list"),
        (None, "NoneType"),
        ({"version": True}, "version True"),
        ({"version": 3}, "version 3"),
        ({"version": 2, "sim": [1]}, "not a mapping"),
        ({"version": 2, "train_seeds": 5}, "train_seeds=5"),
    ],
)
def test_train__damaged_config_json_is_refused(data, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig.from_dict(data)


def test_train__config_keywords_override_its_sim():
    from uavthreat_env import SimConfig

    base = SimConfig(n_uavs=3, observation="grid", reward="team")
    cfg = TrainConfig(sim=base, k=2, scenario="tiny")
    assert cfg.sim.n_uavs == 3 and cfg.sim.k == 2 and cfg.sim.reward == "team"
    weights = TrainConfig().sim.reward_weights
    assert weights["progress"] == 0.5 and weights["exposure"] == 1.0
    env_cfg = cfg.env_kwargs("grid")["config"]
    assert env_cfg.reward_weights["progress"] == 0.0 and env_cfg.reward_weights["exposure"] == 0.0
    assert env_cfg.k == 2
    with pytest.raises(TypeError, match="unexpected keyword argument 'speed'"):
        TrainConfig(speed=1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'progress_reward'"):
        TrainConfig(progress_reward=0.5)  # the weight is reward_weights["progress"]
    with pytest.raises(ValueError, match="k=4 exceeds"):
        TrainConfig(n_uavs=3, k=4)


def test_train_configs__the_learners_discount_is_the_envs():
    """The progress shaping discounts by the learner's gamma: TrainConfig's (a hyperparameter)
    and RLlib's (a field, which used to be routed to ``sim`` and lost) reach the env, and a
    ``sim`` discount that differs from the learner's is refused instead of overwritten."""
    from baselines.training.rllib_engine import RLlibTrainConfig

    assert TrainConfig(scenario="tiny", hyperparameters={"gamma": 0.97}).train_sim().gamma == 0.97
    rl = RLlibTrainConfig(gamma=0.999)
    assert rl.gamma == 0.999 and rl.env_kwargs()["config"].gamma == 0.999
    with pytest.raises(ValueError, match=r"sim gamma=0.9 is not .* hyperparameters\['gamma'\]"):
        TrainConfig(scenario="tiny", gamma=0.9)
    with pytest.raises(ValueError, match=r"sim gamma=0.9 is not the learner's discount gamma"):
        RLlibTrainConfig(sim=rl.sim.replace(gamma=0.9))
