"""Faults of long training runs: a full disk while saving, a run killed mid-way, ``--resume``.

The killed run is a real ``uavthreat train`` subprocess on the tiny scenario, SIGKILLed as soon
as its first checkpoint exists; every test stays well under a minute.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from baselines.agents import load_agent  # noqa: E402
from baselines.training.model_io import read_weights  # noqa: E402
from baselines.training.train_config import TrainConfig  # noqa: E402
from baselines.training.trainer import latest_checkpoint, save_model  # noqa: E402
from uavthreat.cli.train_settings import parse_hyperparameter  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
TIMESTEPS = 20_000
ARGS = [  # PPO: the algorithm that writes checkpoints (the default imitates in one pass)
    "train",
    "--algo",
    "ppo",
    "--scenario",
    "tiny",
    "--timesteps",
    str(TIMESTEPS),
    "--eval-every",
    str(TIMESTEPS),
    "--eval-episodes",
    "5",
    "--checkpoint-every",
    "1000",
    "--no-progress",
]


def _cli(out: Path, *extra: str, **kwargs) -> subprocess.Popen:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.Popen(
        [sys.executable, "-m", "uavthreat", *ARGS, "--out", str(out), *extra],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        **kwargs,
    )


def _checkpoints(out: Path) -> list[Path]:
    return sorted((out / "checkpoints").glob("model_*_steps.zip"))


class _FullDisk:
    """A model whose save writes part of a zip, then fails as a full disk does."""

    def save(self, f) -> None:
        f.write(b"PK\x03\x04 half a zip")
        raise OSError(errno.ENOSPC, "No space left on device")


# ------------------------------------------------------------------------------ atomic saves
def test_save_model__a_full_disk_keeps_the_previous_complete_file(tmp_path):
    from baselines.training.trainer import make_model, make_vec_env

    config = TrainConfig(algo="ppo", scenario="tiny", timesteps=64, eval_every=64)
    env = make_vec_env(config)
    model = make_model(config, env)
    path = tmp_path / "model.zip"
    save_model(model, path)
    before = path.read_bytes()
    assert zipfile.is_zipfile(path)
    with pytest.raises(OSError, match="No space left"):
        save_model(_FullDisk(), path)
    assert path.read_bytes() == before  # not truncated, not replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]  # no temporary left
    assert read_weights(path)["policy.pth"]  # the previous file still loads
    env.close()


def test_save_model__a_full_disk_on_a_first_save_leaves_no_file(tmp_path):
    with pytest.raises(OSError):
        save_model(_FullDisk(), tmp_path / "model.zip")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------ kill and resume
def test_train__killed_run_keeps_a_loadable_checkpoint_and_resumes(tmp_path):
    out = tmp_path / "run"
    proc = _cli(out)
    deadline = (
        time.monotonic() + 240
    )  # a hang guard: a loaded machine or a first numba compile is slow
    while not _checkpoints(out) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before its first checkpoint"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "model.zip").exists()  # killed before the end
    ck = _checkpoints(out)
    assert ck and all(zipfile.is_zipfile(p) for p in ck)  # complete files only
    config = TrainConfig.from_dict(json.loads((out / "config.json").read_text()))
    found = latest_checkpoint(out, config)
    assert found is not None
    path, steps, model = found
    assert 0 < steps < TIMESTEPS and model.num_timesteps == steps

    # a damaged newer checkpoint (a disk fault) is skipped, and said so: the last complete one
    # is used; its record names other bytes
    damaged = out / "checkpoints" / f"model_{steps + 1}_steps.zip"
    damaged.write_bytes(path.read_bytes()[:100])
    record = json.loads(path.with_suffix(".json").read_text())
    damaged.with_suffix(".json").write_text(json.dumps({**record, "num_timesteps": steps + 1}))
    lines: list[str] = []
    assert latest_checkpoint(out, config, say=lines.append)[1] == steps
    assert len(lines) == 1 and damaged.name in lines[0] and "other bytes" in lines[0]
    damaged.unlink()
    damaged.with_suffix(".json").unlink()
    before = {p.name: p.stat().st_mtime_ns for p in _checkpoints(out)}

    resumed = _cli(out, "--resume")
    stdout, stderr = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, stderr
    model, config = load_agent(out)
    assert config.timesteps == TIMESTEPS
    # it continued from the checkpoint: the remaining steps only, earlier checkpoints untouched
    assert TIMESTEPS <= model.num_timesteps < TIMESTEPS + 2048
    after = {p.name: p.stat().st_mtime_ns for p in _checkpoints(out)}
    assert all(after[name] == t for name, t in before.items())
    assert max(int(n.split("_")[1]) for n in after) >= TIMESTEPS


def test_train__resume_with_another_config_is_refused(tmp_path):
    out = tmp_path / "run"
    first = _cli(out)
    _, stderr = first.communicate(timeout=120)
    assert first.returncode == 0, stderr
    config_before = (out / "config.json").read_text()
    other = _cli(out, "--resume", "--seed", "7")
    _, stderr = other.communicate(timeout=60)
    assert other.returncode == 2
    assert "--resume" in stderr and "seed" in stderr and "7" in stderr
    assert (out / "config.json").read_text() == config_before  # the run is left as it was


def test_train__resume_needs_a_started_run(tmp_path):
    proc = _cli(tmp_path / "empty", "--resume")
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "config.json" in stderr and "is missing" in stderr


# ------------------------------------------------------------------------------ --hp
@pytest.mark.parametrize("text", ["gamma=abc", "learning_rate=fast", "n_steps=true", "gamma="])
def test_hp__a_numeric_hyperparameter_must_be_a_number(text):
    import argparse

    key, _, raw = text.partition("=")
    with pytest.raises(argparse.ArgumentTypeError, match=rf"--hp {key}=.*{key!r} is a number"):
        parse_hyperparameter(text)
    assert raw in str(pytest.raises(argparse.ArgumentTypeError, parse_hyperparameter, text).value)


def test_hp__numbers_and_other_keys_pass():
    assert parse_hyperparameter("gamma=0.95") == ("gamma", 0.95)
    assert parse_hyperparameter("n_steps=64") == ("n_steps", 64)
    assert parse_hyperparameter('policy_kwargs={"net_arch": [32]}') == (
        "policy_kwargs",
        {"net_arch": [32]},
    )


def test_hp__cli_error_names_the_hyperparameter_and_value(tmp_path):
    proc = _cli(tmp_path / "run", "--hp", "gamma=abc")
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "gamma" in stderr and "'abc'" in stderr and "give e.g." in stderr
    assert "could not convert" not in stderr
