"""``uavthreat train --algo bc|dagger|bc+ppo``, ``--policy``, ``--init-from``, the random-map
defaults and ``uavthreat evaluate --eval-seeds`` (smoke runs on small maps)."""

from __future__ import annotations

import json
import re

import pytest
import torch

from baselines.agents import load_agent
from baselines.networks.planner_vin import PlannerPolicy
from baselines.training.train_config import DEFAULT_EVAL_SEEDS, DEFAULT_TRAIN_SEEDS, TrainConfig
from baselines.training.trainer import make_model, make_vec_env
from uavthreat.cli.parser import build_parser, main
from uavthreat.cli.train import config_from_args, resolve_defaults

SMALL = ["--set", "rows=10", "--set", "cols=10", "--set", "k=2"]


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _args(*argv: str):
    return build_parser().parse_args(["train", *argv, "--out", "unused"])


def test_random_map_defaults_are_the_imitation_recipe_on_disjoint_maps():
    d = resolve_defaults(_args("--scenario", "random-areas"))
    assert d == dict(
        algo="dagger",
        policy="planner-vin",
        observation="grid",
        train_seeds=DEFAULT_TRAIN_SEEDS,
        eval_seeds=DEFAULT_EVAL_SEEDS,
    )
    lo, hi = DEFAULT_TRAIN_SEEDS
    assert hi <= DEFAULT_EVAL_SEEDS[0] or DEFAULT_EVAL_SEEDS[1] <= lo
    tiny = config_from_args(_args("--scenario", "tiny"))  # one map: imitation, no seed ranges
    assert (tiny.algo, tiny.policy, tiny.sim.observation, tiny.train_seeds) == (
        "dagger",
        "planner-vin",
        "grid",
        None,
    )
    ppo = config_from_args(_args("--scenario", "tiny", "--algo", "ppo"))
    assert (ppo.policy, ppo.sim.observation) == ("mlp", "local")
    assert resolve_defaults(_args("--scenario", "tiny", "--init-from", "RUN"))["algo"] == "ppo"
    # a map-wide policy picks the grid observation by itself
    cfg = config_from_args(_args("--scenario", "tiny", "--policy", "vin"))
    assert cfg.sim.observation == "grid"


def test_map_wide_policy_with_local_observation_is_refused():
    with pytest.raises(ValueError, match="needs observation='grid'"):
        config_from_args(
            _args("--scenario", "tiny", "--policy", "planner-vin", "--observation", "local")
        )
    with pytest.raises(ValueError, match="needs observation='grid'"):
        TrainConfig(scenario="tiny", policy="cnn", observation="local")


def test_dagger_run_saves_a_reloadable_planner_policy_and_held_out_evaluation(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        ["train", "--scenario", "random-areas", *SMALL, "--timesteps", "1500", "--seed", "1"]
        + ["--out", str(out), "--no-progress", "--eval-episodes", "8", "--hp", "maps_per_round=4"]
    )
    assert code == 0
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["algo"], cfg["policy"], cfg["sim"]["observation"]) == (
        "dagger",
        "planner-vin",
        "grid",
    )
    rows = (out / "progress.csv").read_text().splitlines()
    flown = int(rows[-1].split(",")[0])
    assert 0 < flown <= 1500 + 400  # the budget counts imitation transitions (one map over)
    model, config = load_agent(out)
    assert isinstance(model.policy, PlannerPolicy)
    assert config.policy == "planner-vin"
    capsys.readouterr()
    # overlaps train_seeds: refused in one line
    assert main(["evaluate", "--model", str(out), "--eval-seeds", "5:10", "--episodes", "4"]) == 2
    assert "overlaps" in capsys.readouterr().err
    assert (
        main(
            ["evaluate", "--model", str(out), "--eval-seeds", "2000000:2000004"]
            + ["--episodes", "4", "--json"]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"]["episodes"] == 4 and summary["reference"]["p_at_least_1"] > 0


def test_bc_plus_ppo_counts_imitation_in_the_budget(tmp_path):
    out = tmp_path / "bcppo"
    code = main(
        [
            "train",
            "--scenario",
            "tiny",
            "--algo",
            "bc+ppo",
            "--timesteps",
            "2000",
            "--out",
            str(out),
        ]
        + ["--no-progress", "--eval-episodes", "4", "--hp", "maps_per_round=1"]
    )
    assert code == 0
    steps = [int(r.split(",")[0]) for r in (out / "progress.csv").read_text().splitlines()[1:]]
    assert steps[-1] <= 2000 + 16 * 32  # imitation + PPO within the budget (+ one rollout)
    model, config = load_agent(out)
    assert config.algo == "bc+ppo" and type(model).__name__ == "PPO"


def test_init_from_starts_ppo_from_the_run_weights(tmp_path):
    out = tmp_path / "src"
    assert (
        main(
            [
                "train",
                "--engine",
                "sb3",
                "--scenario",
                "tiny",
                "--algo",
                "ppo",
                "--timesteps",
                "512",
                "--out",
                str(out),
                "--no-progress",
            ]
            + ["--eval-episodes", "2", "--seed", "3"]
        )
        == 0
    )
    src, _ = load_agent(out)
    cfg = TrainConfig(scenario="tiny", timesteps=512, init_from=str(out), seed=9)
    model = make_model(cfg, make_vec_env(cfg))
    fresh = make_model(TrainConfig(scenario="tiny", timesteps=512, seed=9), make_vec_env(cfg))
    for (k, a), b in zip(
        model.policy.state_dict().items(), src.policy.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b), k
    assert any(
        not torch.equal(a, c)
        for a, c in zip(
            model.policy.state_dict().values(), fresh.policy.state_dict().values(), strict=True
        )
    )
    bad = TrainConfig(scenario="tiny", observation="grid", init_from=str(out))
    with pytest.raises(ValueError, match="another network"):
        make_model(bad, make_vec_env(bad))


@pytest.mark.parametrize(
    ("algo", "policy", "extractor"),
    [("bc", "mlp", "FlattenExtractor"), ("bc", "cnn", "GridCNN"), ("ppo", "vin", "StandardVIN")],
)
def test_every_policy_trains_saves_and_reloads(tmp_path, algo, policy, extractor):
    out = tmp_path / policy
    argv = ["train", "--scenario", "tiny", "--algo", algo, "--policy", policy]
    argv += ["--timesteps", "600", "--out", str(out), "--no-progress", "--eval-episodes", "2"]
    assert main([*argv, "--hp", "maps_per_round=1"] if algo == "bc" else argv) == 0
    model, config = load_agent(out)
    assert config.policy == policy
    assert type(model.policy.features_extractor).__name__ == extractor
    expected = "local" if policy == "mlp" else "grid"  # map-wide policies pick grid themselves
    assert config.sim.observation == expected


def test_train__resume_refuses_imitation_runs(tmp_path):
    from baselines.training.train_config import TrainConfig
    from baselines.training.trainer import train

    for algo in ("bc", "dagger", "bc+ppo"):
        with pytest.raises(ValueError, match=r"--resume continues PPO.*algo='" + re.escape(algo)):
            train(
                TrainConfig(algo=algo, scenario="tiny", timesteps=64), tmp_path / algo, resume=True
            )
