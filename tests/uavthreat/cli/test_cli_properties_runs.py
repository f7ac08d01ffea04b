"""Property-based bad-input suite for the run directories and user code the commands take in:
``uavthreat train --resume`` and ``uavthreat benchmark-rl --suite ... --policy``.

``train --resume`` gets a finished tiny run with generated damage to one to three of its files
(``config.json``, ``progress.csv``, ``model.zip`` and ``model.json``, a checkpoint and its
record, foreign checkpoints under any step name, some carrying a pickled payload, FIFOs and
directories in place of files, truncations and bit flips). The property: exit 2 with ONE line
``uavthreat: error: ...`` naming the file or ``--resume`` and nothing of the run changed, or
exit 0 with the run finished byte for byte as it was, or trained on to a loadable final
model; never a traceback, a hang or a temporary file left; never the payload run.

``benchmark-rl --policy`` gets a generated policy module that raises (any exception,
``SystemExit`` and ``KeyboardInterrupt`` included), exits, kills itself, hangs or returns bad
actions, at import, in its factory or in ``predict`` (after some calls). The property: exit 2
with one line naming ``--policy`` (a module that fails at import, nothing written), exit 1 with
the failed run reported in one line and complete outputs, or exit 0 with the policy scored;
never a traceback (from the command or its child process), never a hang.

Set ``UAVTHREAT_FUZZ_LOG=FILE`` to append one line per generated input (category, exit code).
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import pickle
import shutil
import string
import time
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.scratch import example_dir
from tests.uavthreat.cli.test_cli_properties import (
    EXAMPLES,
    JSON_VALUE,
    SETTINGS,
    json_text,
    log,
    time_limit,
)
from uavthreat.cli import parser as cli

pytest.importorskip("stable_baselines3")

from baselines.agents import load_agent  # noqa: E402
from baselines.training.model_io import read_record  # noqa: E402
from baselines.training.train_config import TrainConfig  # noqa: E402

LIMIT = 60  # [s] per generated input: more is a hang
RUN_TIMEOUT = 2  # [s] --run-timeout of the generated policies (a hang costs this much)

# ------------------------------------------------------------------ train --resume
TRAIN = ["train", "--algo", "ppo", "--scenario", "tiny", "--timesteps", "1024"]
TRAIN += ["--eval-every", "1024", "--eval-episodes", "2", "--checkpoint-every", "512"]
TRAIN += ["--no-progress"]
RUN_FILES = {
    "config": "config.json",
    "log": "progress.csv",
    "model": "model.zip",
    "model_record": "model.json",
    "checkpoint": "checkpoints/model_512_steps.zip",
    "checkpoint_record": "checkpoints/model_512_steps.json",
    "last_checkpoint": "checkpoints/model_1024_steps.zip",
}


class Payload:
    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("resume-fuzz") / "run"
    assert cli.main([*TRAIN, "--out", str(out)]) == 0
    return out


def snapshot(run: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(run)): hashlib.sha256(p.read_bytes()).digest()
        for p in sorted(run.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


def with_payload(src: Path, dest: Path, marker: Path) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            raw = zin.read(info.filename)
            if info.filename == "data":
                data = json.loads(raw)
                blob = base64.b64encode(pickle.dumps(Payload(str(marker)))).decode()
                data["policy_class"] = {":type:": "<class 'abc.ABCMeta'>", ":serialized:": blob}
                raw = json.dumps(data).encode()
            zout.writestr(info.filename, raw)


CONTENT = st.one_of(
    st.sampled_from(["fifo", "dir", "delete", "truncate", "flip", "edit"]),
    JSON_VALUE.map(lambda v: json_text(v).encode()),
    st.binary(max_size=64),
)
STEP_TEXT = st.one_of(
    st.integers(-5, 3000).map(str),
    st.sampled_from(
        ["abc", "", "nan", "1e3", "512.5", "true", "null", "[1]", "99999999999999999999"]
    ),
    st.text(string.printable, max_size=6),
)


def damage(data, run: Path, target: str, marker: Path, pristine: Path) -> str:
    """Apply one drawn damage to ``target`` of ``run``; return its label. A foreign checkpoint
    is made from ``pristine``'s (the undamaged run): another target may have damaged ``run``'s
    own, which is no zip to put a payload in."""
    if target == "unfinish":  # killed before its final model: the resume trains
        for name in ("model.zip", "model.json"):
            if (run / name).is_file() or (run / name).is_fifo():
                (run / name).unlink()
        return target
    if target == "foreign":
        steps = data.draw(st.integers(-3, 2**70), label="foreign steps")
        dest = run / "checkpoints" / f"model_{steps}_steps.zip"
        src = pristine / RUN_FILES["checkpoint"]
        if data.draw(st.booleans(), label="payload"):
            with_payload(src, dest, marker)
        else:
            shutil.copyfile(src, dest)
        if (
            data.draw(st.booleans(), label="copied record")
            and (run / RUN_FILES["checkpoint_record"]).is_file()
        ):
            shutil.copyfile(run / RUN_FILES["checkpoint_record"], dest.with_suffix(".json"))
        return "foreign"
    path = run / RUN_FILES[target]
    kind = data.draw(CONTENT, label=f"{target} content")
    old = path.read_bytes() if path.is_file() else b""
    if path.is_dir():
        shutil.rmtree(path)
    elif os.path.lexists(path):
        path.unlink()
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dir":
        path.mkdir()
    elif kind == "delete":
        pass
    elif kind == "truncate":
        path.write_bytes(old[: data.draw(st.integers(0, max(len(old) - 1, 0)), label="cut")])
    elif kind == "flip":
        if old:
            i = data.draw(st.integers(0, len(old) * 8 - 1), label="bit")
            flipped = bytearray(old)
            flipped[i // 8] ^= 1 << (i % 8)
            old = bytes(flipped)
        path.write_bytes(old)
    elif kind == "edit" and target == "log":
        steps = data.draw(st.lists(STEP_TEXT, min_size=1, max_size=3), label="log timesteps")
        path.write_text("timesteps,k\n" + "".join(f"{s},1\n" for s in steps))
    elif kind == "edit" and target.endswith("record") and old:
        doc = json.loads(old)
        key = data.draw(
            st.sampled_from(["num_timesteps", "sha256", "config_sha256", "finished", "format"]),
            label="record key",
        )
        doc[key] = data.draw(JSON_VALUE, label="record value")
        path.write_text(json_text(doc))
    elif kind == "edit":
        path.write_bytes(old)  # nothing to edit: left as it was
    else:
        path.write_bytes(kind)
    return f"{target}:{kind if isinstance(kind, str) else type(kind).__name__}"


TARGETS = st.lists(st.sampled_from([*RUN_FILES, "foreign"]), min_size=1, max_size=3, unique=True)


@settings(SETTINGS, max_examples=max(1, EXAMPLES // 3))
@given(data=st.data(), finished=st.booleans(), targets=TARGETS)
def test_cli_properties__train_resume_damaged_runs(capfd, finished_run, data, finished, targets):
    run = example_dir() / "run"
    shutil.copytree(finished_run, run)
    marker = run.parent / "payload-ran"
    # a finished run is checked first; the damage to the rest matters for an unfinished one
    labels = [] if finished else [damage(data, run, "unfinish", marker, finished_run)]
    labels += [damage(data, run, t, marker, finished_run) for t in targets]
    before = snapshot(run)
    with time_limit(LIMIT):
        code = cli.main([*TRAIN, "--out", str(run), "--resume"])
    out, err = capfd.readouterr()
    log("resume:" + "+".join(labels), code)
    assert not marker.exists(), "a model file's payload ran"
    assert "Traceback" not in err, err
    assert code in (0, 2), (labels, code, err)
    leftovers = [p for p in run.rglob(".*") if p.name.endswith(".tmp")]
    assert not leftovers, leftovers
    if code == 2:  # the error is one line, after the lines saying what --resume skipped
        lines = err.splitlines()
        errors = [ln for ln in lines if ln.startswith("uavthreat: error: ")]
        assert len(errors) == 1 and lines[-1] == errors[0], (labels, err)
        assert all(ln.startswith("uavthreat train: ") for ln in lines[:-1]), (labels, err)
        names = ["--resume", "config.json", "progress.csv", "model.zip", "model.json", "--out"]
        assert any(n in errors[0] for n in names), (labels, errors[0])
        assert snapshot(run) == before  # refused: nothing of the run changed
    elif "is finished" in out:
        assert snapshot(run) == before  # finished: left byte for byte
    else:  # trained on: a final model that loads and is recorded
        model, config = load_agent(run)
        assert read_record(run / "model.zip", (run / "model.zip").read_bytes(), config)["finished"]
        assert isinstance(config, TrainConfig) and model.num_timesteps >= 1024
        rows = (run / "progress.csv").read_text().splitlines()
        assert rows[0].startswith("timesteps,") and len(rows) >= 2


# ------------------------------------------------------------------ benchmark-rl --policy
POLICY_TEMPLATE = """
import os, signal, sys, time

CALLS = [0]


class Policy:
    def predict(self, observation):
        CALLS[0] += 1
        if {predict_fails} and CALLS[0] > {after}:
            {predict_body}
        return int(observation["action_mask"].argmax())


def make(seed=0):
    if {factory_fails}:
        {factory_body}
    return Policy()


if {import_fails}:
    {import_body}
"""
RAISES = [
    "raise RuntimeError('boom')",
    "raise ValueError('--policy is fine, honestly')",
    "raise TypeError('t')",
    "raise KeyError('k')",
    "raise MemoryError",
    "raise RecursionError('deep')",
    "raise KeyboardInterrupt",
    "raise SystemExit(0)",
    "raise SystemExit(3)",
    "raise SystemExit('bye')",
    "raise GeneratorExit",
    "raise BaseException('base')",
]
DIES = [
    "os._exit(0)",
    "os._exit(7)",
    "os.kill(os.getpid(), signal.SIGKILL)",
    "os.kill(os.getpid(), signal.SIGTERM)",
    "os.kill(os.getpid(), signal.SIGINT); time.sleep(5)",
]
RETURNS = ["return None", "return -1", "return 99", "return 'up'", "return 1.5",
           "return float('nan')", "return [0]", "return {}", "return 2**70", "return True",
           "return object()"]  # fmt: skip
HANGS = ["time.sleep(600)", "while True: pass"]


@st.composite
def policy_source(draw):
    where = draw(st.sampled_from(["import", "factory", "predict", "nowhere"]))
    pool = RAISES + DIES + (RETURNS if where != "import" else []) + (HANGS if where != "import" else [])  # fmt: skip
    body = draw(st.sampled_from(pool)) if where != "nowhere" else "pass"
    source = POLICY_TEMPLATE.format(
        predict_fails=where == "predict",
        after=draw(st.integers(0, 3)),
        predict_body=body if where == "predict" else "pass",
        factory_fails=where == "factory",
        factory_body=body if where == "factory" else "pass",
        import_fails=where == "import",
        import_body=body if where == "import" else "pass",
    )
    return where, body, source


@pytest.fixture(scope="module")
def normalised(tmp_path_factory) -> Path:
    from uavthreat.rlbench import run_benchmark

    out = tmp_path_factory.mktemp("policy-fuzz") / "bench"
    run_benchmark("smoke", ["random"], 1, out, tasks=["tiny"], figures=False)
    return out


@settings(SETTINGS, max_examples=max(1, EXAMPLES // 10))  # a child process each: ~3 s
@given(policy=policy_source())
def test_cli_properties__benchmark_policies(capfd, normalised, policy):
    where, body, source = policy
    tmp = example_dir()
    module = tmp / "generated_policy.py"
    module.write_text(source)
    out = tmp / "bench"
    shutil.copytree(normalised, out)
    argv = ["benchmark-rl", "--suite", "smoke", "--tasks", "tiny", "--seeds", "1", "--no-figures"]
    argv += ["--policy", f"{module}:make", "--name", "generated", "--run-timeout", str(RUN_TIMEOUT)]
    t0 = time.monotonic()
    with time_limit(LIMIT):
        code = cli.main([*argv, "--out", str(out)])
    elapsed = time.monotonic() - t0
    _, err = capfd.readouterr()
    log(f"policy:{where}", code)
    assert "Traceback" not in err, (where, body, err)
    assert code in (0, 1, 2), (where, body, code, err)
    lines = err.splitlines()
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("uavthreat: error: --policy"), err
        assert where == "import", (body, err)
        return
    doc = json.loads((out / "results.json").read_text())
    failures = json.loads((out / "failures.json").read_text())
    if code == 1:
        assert lines[-1].startswith("uavthreat: 1 run(s) of --policy failed"), err
        assert [ln for ln in lines if ln.startswith("FAILED generated on tiny, seed 0: ")], err
        assert [f["agent"] for f in failures] == ["generated"] and "generated" not in doc["agents"]
    else:
        assert failures == [] and "generated" in doc["agents"], err
    assert elapsed < LIMIT
