"""``uavthreat train --engine batched``: the engine rule, IPPO/MAPPO runs, logs, evaluate."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from uavthreat.cli.parser import build_parser, main  # noqa: E402
from uavthreat.cli.train import ppo_config_from_args, resolve_engine  # noqa: E402


def _args(*argv: str):
    return build_parser().parse_args(["train", *argv, "--out", "unused"])


@pytest.mark.parametrize(
    ("argv", "engine"),
    [
        (["--algo", "ppo"], "batched"),
        (["--algo", "mappo"], "batched"),
        (["--algo", "ppo", "--resume"], "sb3"),
        (["--algo", "ppo", "--checkpoint-every", "100"], "sb3"),
        (["--algo", "ppo", "--engine", "sb3"], "sb3"),
        (["--algo", "dqn"], "sb3"),
        ([], "sb3"),  # the imitation default
        (["--algo", "ppo", "--policy", "planner-vin"], "sb3"),  # SB3's PlannerPolicy, as before
        (["--algo", "ppo", "--policy", "planner-vin", "--engine", "batched"], "batched"),
        (["--algo", "mappo", "--policy", "planner-vin"], "batched"),
    ],
)
def test_train__engine_rule(argv, engine):
    assert resolve_engine(_args(*argv)) == engine


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--algo", "mappo", "--engine", "sb3"], "--engine batched"),
        (["--algo", "dqn", "--engine", "batched"], "ppo, ippo and mappo"),
        (["--algo", "ippo", "--resume"], "sb3 engine"),
        (["--algo", "ippo", "--policy", "planner-vin", "--resume"], "sb3 engine"),
        (["--algo", "mappo", "--policy", "vin"], "vin and team-planner-vin"),
    ],
)
def test_train__engine_refusals_name_the_fix(argv, match):
    with pytest.raises(ValueError, match=match):
        resolve_engine(_args(*argv))


def test_train__hp_keys_of_the_batched_engine():
    cfg = ppo_config_from_args(_args("--algo", "ppo", "--hp", "n_steps=8", "--hp", "ent_coef=0.02"))
    assert (cfg.n_steps, cfg.ent_coef, cfg.n_episodes) == (8, 0.02, 1024)
    with pytest.raises(ValueError, match="momentum"):
        ppo_config_from_args(_args("--algo", "ppo", "--hp", "momentum=0.9"))


def test_train__batched_planner_vin_reads_the_grid():
    cfg = ppo_config_from_args(_args("--algo", "mappo", "--policy", "planner-vin", "--n-uavs", "2"))
    assert (cfg.policy, cfg.sim.observation, cfg.algo) == ("planner-vin", "grid", "mappo")


def test_train__mappo_run_logs_and_evaluates(tmp_path, capsys):
    out, logs = tmp_path / "run", tmp_path / "logs"
    argv = ["train", "--algo", "mappo", "--scenario", "tiny", "--n-uavs", "2", "--timesteps",
            "600", "--n-episodes", "16", "--hp", "n_steps=8", "--hp", "batch_size=128",
            "--eval-episodes", "4", "--out", str(out), "--log-dir", str(logs), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    assert "trained mappo (batched)" in capsys.readouterr().out
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["algo"] == "mappo" and cfg["sim"]["n_uavs"] == 2
    run = logs / "mappo-tiny-seed0"
    assert (run / "train.csv").is_file() and any(run.glob("events.out.tfevents.*"))
    assert main(["evaluate", "--model", str(out), "--episodes", "4", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"]["episodes"] == 4 and summary["model"]["n_uavs"] == 2


def test_train__resume_of_a_batched_run_says_the_engine_keeps_no_checkpoints(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["train", "--algo", "ppo", "--scenario", "tiny", "--timesteps", "300",
            "--n-episodes", "16", "--hp", "n_steps=8", "--hp", "batch_size=128",
            "--eval-episodes", "4", "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    before = (out / "config.json").read_text()
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "batched engine" in err and "new --out" in err, err
    assert (out / "config.json").read_text() == before


@pytest.mark.parametrize(
    "other, argv",
    [
        ("model.pt", ["--algo", "dagger"]),  # an SB3-engine run into a batched run's directory
        ("model.zip", ["--algo", "ppo", "--engine", "batched"]),  # and the other way round
    ],
)
def test_train__refuses_a_directory_of_the_other_engines_run(tmp_path, capsys, other, argv):
    """Both models side by side had left a directory that evaluate could not read."""
    from tests.uavthreat.cli.errors import one_error_line

    (tmp_path / other).write_bytes(b"a run of the other engine")
    line = one_error_line(
        capsys, ["train", "--scenario", "tiny", *argv, "--timesteps", "300", "--out", tmp_path]
    )
    assert "holds" in line and f"({other})" in line and "train into a new --out" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == [other]
