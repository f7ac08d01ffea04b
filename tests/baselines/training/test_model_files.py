"""Model files that are not what they claim: payloads, foreign checkpoints, damaged run directories.

A loaded model is rebuilt from the run's ``config.json`` and only its weights are read
(``baselines.training.model_io``): a pickled payload in ``model.zip`` never runs, a checkpoint's
steps come from its record and not its name, a finished run is left byte for byte, and every
damaged file of a run directory is one line naming it (exit 2) or a skipped checkpoint named in
a message, never a traceback or a hang. The runs are tiny PPO runs on ``tiny`` made in-process.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from baselines.agents import load_agent  # noqa: E402
from baselines.training.model_io import (  # noqa: E402
    ModelFileError,
    config_digest,
    make_model,
    make_vec_env,
    read_weights,
    record_path,
    save_model,
)
from baselines.training.train_config import TrainConfig  # noqa: E402
from baselines.training.trainer import latest_checkpoint  # noqa: E402
from uavthreat.cli.parser import main  # noqa: E402

TIMESTEPS = 1024  # two rollouts of 16 envs x 32 steps; checkpoints at 512 and 1024
ARGS = ["train", "--algo", "ppo", "--scenario", "tiny", "--timesteps", str(TIMESTEPS)]
ARGS += ["--eval-every", str(TIMESTEPS), "--eval-episodes", "2", "--checkpoint-every", "512"]
ARGS += ["--no-progress"]


class Payload:
    """Unpickling this creates the file ``path``: the code a foreign model file would run."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main([*ARGS, "--out", str(out)]) == 0
    return out


@pytest.fixture
def run(finished_run, tmp_path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(finished_run, copy)
    return copy


def killed(run: Path) -> Path:
    """The run as if killed after its 512-step checkpoint (no final model, no later one)."""
    for name in ("model.zip", "model.json", "checkpoints/model_1024_steps.zip"):
        (run / name).unlink()
    (run / "checkpoints/model_1024_steps.json").unlink()
    return run


def config_of(run: Path) -> TrainConfig:
    return TrainConfig.from_dict(json.loads((run / "config.json").read_text()))


def with_payload(src: Path, dest: Path, marker: Path, member: str = "data") -> None:
    """``src`` with ``member`` carrying :class:`Payload`: in ``data`` as SB3's cloudpickle
    entry (``":serialized:"``), or as a whole pickled ``.pth``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            raw = zin.read(info.filename)
            if info.filename == member == "data":
                data = json.loads(raw)
                blob = base64.b64encode(pickle.dumps(Payload(marker))).decode()
                data["policy_class"] = {":type:": "<class 'abc.ABCMeta'>", ":serialized:": blob}
                raw = json.dumps(data).encode()
            elif info.filename == member:
                import torch

                buf = io.BytesIO()
                torch.save({"weight": Payload(marker)}, buf)
                raw = buf.getvalue()
            zout.writestr(info.filename, raw)


# ------------------------------------------------------------------ no code from a model file
def test_load_agent__a_payload_in_data_never_runs(run, tmp_path, capsys):
    marker = tmp_path / "payload-ran"
    with_payload(run / "model.zip", tmp_path / "model.zip", marker)
    shutil.copy(tmp_path / "model.zip", run / "model.zip")
    model, config = load_agent(run)
    assert not marker.exists()
    assert config.algo == "ppo" and model.policy is not None
    # the same file through the command line (evaluate): still nothing runs
    code, out, err = cli(capsys, "evaluate", "--model", run, "--episodes", "2")
    assert code == 0, err
    assert not marker.exists()


def test_load_agent__a_pickled_object_in_the_weights_is_refused_by_name(run, tmp_path, capsys):
    marker = tmp_path / "payload-ran"
    with_payload(run / "model.zip", tmp_path / "model.zip", marker, member="policy.pth")
    shutil.copy(tmp_path / "model.zip", run / "model.zip")
    with pytest.raises(ModelFileError, match=r"model\.zip.*'policy\.pth' is not plain weights"):
        load_agent(run)
    code, _, err = cli(capsys, "evaluate", "--model", run, "--episodes", "2")
    assert code == 2 and err.count("\n") == 1 and "policy.pth" in err
    assert not marker.exists()


def test_resume__a_payload_checkpoint_never_runs_and_is_named(run, tmp_path, capsys):
    marker = tmp_path / "payload-ran"
    killed(run)
    bad = run / "checkpoints" / "model_99999_steps.zip"
    with_payload(run / "checkpoints/model_512_steps.zip", bad, marker)
    code, _, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 0, err
    assert not marker.exists()
    assert f"skipped {str(bad)!r}" in err and "no record" in err
    assert "continuing from" in err and "model_512_steps.zip" in err


@pytest.mark.parametrize(
    "member, damage",
    [
        ("policy.pth", b"not a torch file"),
        ("policy.pth", None),  # missing
        ("../policy.pth", b"x"),
    ],
)
def test_read_weights__damaged_members_are_refused_by_name(finished_run, tmp_path, member, damage):
    src = finished_run / "model.zip"
    dest = tmp_path / "m.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            if info.filename != "policy.pth":
                zout.writestr(info.filename, zin.read(info.filename))
        if damage is not None:
            zout.writestr(member, damage)
    with pytest.raises(ModelFileError, match=str(dest)):
        read_weights(dest)


def test_read_weights__not_a_zip_a_fifo_and_a_directory_are_refused(tmp_path):
    (tmp_path / "junk.zip").write_bytes(b"PK\x03\x04 half a zip")
    os.mkfifo(tmp_path / "fifo.zip")
    (tmp_path / "dir.zip").mkdir()
    for name in ("junk.zip", "fifo.zip", "dir.zip", "absent.zip"):
        with pytest.raises(ModelFileError, match=name):
            read_weights(tmp_path / name)


# ------------------------------------------------------------------ finished runs, names
def test_resume__a_finished_run_is_left_byte_identical(run, capsys):
    before = {p: sha(p) for p in run.rglob("*") if p.is_file()}
    code, out, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 0, err
    assert "is finished" in out and "model.zip is left as it is" in out
    assert {p: sha(p) for p in run.rglob("*") if p.is_file()} == before


def test_resume__a_checkpoint_name_does_not_give_its_steps(run, capsys):
    # a foreign zip named far beyond the budget, holding 512-step weights
    ck = run / "checkpoints"
    shutil.copy(ck / "model_512_steps.zip", ck / "model_99999999_steps.zip")
    final = sha(run / "model.zip")
    code, out, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 0 and "is finished" in out  # the finished run says so ...
    assert sha(run / "model.zip") == final  # ... and keeps its final model
    # a killed run: the foreign name is skipped, the run continues from its real checkpoint
    killed(run)
    code, out, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 0, err
    assert "skipped" in err and "model_99999999_steps.zip" in err
    assert "continuing from" in err and "(512 of 1024 steps)" in err
    model, _ = load_agent(run)
    assert model.num_timesteps >= TIMESTEPS  # trained on, not a 512-step model renamed


def test_resume__a_copied_record_keeps_its_recorded_steps(run):
    killed(run)
    ck = run / "checkpoints"
    shutil.copy(ck / "model_512_steps.zip", ck / "model_99999999_steps.zip")
    shutil.copy(ck / "model_512_steps.json", ck / "model_99999999_steps.json")
    path, steps, model = latest_checkpoint(run, config_of(run))
    assert steps == 512 and model.num_timesteps == 512


def test_resume__a_model_zip_without_its_final_record_is_refused(run, capsys):
    (run / "model.json").unlink()  # a finished run of an earlier version
    final = sha(run / "model.zip")
    code, _, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 2 and err.count("\n") == 1
    assert "model.zip" in err and "model.json" in err and "move it away" in err
    assert sha(run / "model.zip") == final


# ------------------------------------------------------------------ damaged run directories
def _damage_config(run: Path, kind: str) -> None:
    path = run / "config.json"
    path.unlink()
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.write_bytes({"list": b"[1, 2]", "null": b"null", "binary": b"\xff\xfe\x00\x81"}[kind])


@pytest.mark.parametrize("kind", ["list", "null", "binary", "fifo"])
def test_resume__a_damaged_config_is_one_line_naming_it(run, capsys, kind):
    _damage_config(run, kind)
    code, _, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 2, err
    assert err.startswith("uavthreat: error: --resume: ") and err.count("\n") == 1, err
    assert "config.json" in err


@pytest.mark.parametrize(
    "text, words",
    [
        ("timesteps,k\nabc,1\n", ["line 2", "'abc'"]),
        ("k,agent_p_all\n1,0.5\n", ["line 2", "timesteps=None"]),
        ("timesteps,k\n512,1\n,1\n", ["line 3"]),
        (b"\xff\xfe\x00timesteps\n", ["not UTF-8"]),
        ("timesteps\n\x00512\n", ["progress.csv"]),
    ],
)
def test_resume__a_damaged_progress_log_is_one_line_naming_it(run, capsys, text, words):
    killed(run)
    log = run / "progress.csv"
    log.write_bytes(text if isinstance(text, bytes) else text.encode())
    code, _, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and "progress.csv" in err, err
    assert all(w in err for w in words), err
    assert not (run / "model.zip").exists()  # refused before training


def test_resume__a_fifo_as_the_newest_checkpoint_is_skipped_not_waited_for(run, capsys):
    killed(run)
    ck = run / "checkpoints"
    os.mkfifo(ck / "model_1024_steps.zip")
    os.mkfifo(ck / "model_1024_steps.json")
    code, _, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 0, err
    assert "skipped" in err and "model_1024_steps.zip" in err and "not a regular file" in err
    assert "continuing from" in err and "model_512_steps.zip" in err


def test_resume__a_checkpoint_of_another_observation_is_skipped_with_a_message(run, capsys):
    killed(run)
    ck = run / "checkpoints"
    config = config_of(run)
    grid = TrainConfig(algo="ppo", scenario="tiny", timesteps=TIMESTEPS, observation="grid")
    env = make_vec_env(grid)
    other = make_model(grid, env)
    env.close()
    # with its own record (another config), and with a record forged for this run's config
    save_model(other, ck / "model_2048_steps.zip", {"num_timesteps": 2048, "finished": False,
                                                    "config_sha256": config_digest(grid)})  # fmt: skip
    save_model(other, ck / "model_4096_steps.zip", {"num_timesteps": 4096, "finished": False,
                                                    "config_sha256": config_digest(config)})  # fmt: skip
    assert record_path(ck / "model_4096_steps.zip").is_file()
    code, _, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 0, err
    assert "model_2048_steps.zip" in err and "another config" in err
    assert "model_4096_steps.zip" in err and "another network" in err
    assert "continuing from" in err and "model_512_steps.zip" in err


@pytest.mark.parametrize("name", ["model.json", "progress.csv", "learning_curve.png"])
def test_resume__a_directory_in_place_of_an_output_is_refused_before_training(run, capsys, name):
    killed(run)
    target = run / name
    if target.exists():
        target.unlink()
    target.mkdir()
    before = sorted(p.name for p in (run / "checkpoints").iterdir())
    code, _, err = cli(capsys, *ARGS, "--out", run, "--resume")
    assert code == 2 and err.count("\n") == 1 and name in err, err
    assert "is a directory" in err or "not a regular file" in err, err
    assert not (run / "model.zip").exists()  # refused before training, not after it
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == before
