"""Property-based bad inputs for the model files of a training run (hypothesis).

A saved ``model.zip`` with random corruption (bit flips, truncations, inserted and zeroed runs
of bytes) is refused by :func:`read_weights` with a ``ModelFileError`` naming it, or reads the
saved weights exactly; a model record with generated fields is refused by :func:`read_record`
naming the record, or is a valid record of that zip and config. Counted in
``tests.uavthreat_env.bad_inputs_cases.COUNTS`` (printed by the last test).
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples

pytest.importorskip("stable_baselines3")

from baselines.training.model_io import (  # noqa: E402
    ModelFileError,
    config_digest,
    make_model,
    make_vec_env,
    read_record,
    read_weights,
    record_path,
)
from baselines.training.train_config import TrainConfig  # noqa: E402
from tests.scratch import example_dir
from tests.uavthreat_env.bad_inputs_cases import BAD, COUNTS, outcome, summary  # noqa: E402

SETTINGS = settings(
    max_examples=examples(int(os.environ.get("UAVTHREAT_FUZZ_EXAMPLES", "30"))),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
CONFIG = TrainConfig(algo="ppo", scenario="tiny", timesteps=64)


@functools.lru_cache(maxsize=1)
def saved() -> tuple[bytes, dict]:
    """The bytes of a saved model zip and its policy weights."""
    import torch

    env = make_vec_env(CONFIG)
    model = make_model(CONFIG, env)
    env.close()
    buf = io.BytesIO()
    model.save(buf)
    weights = {k: v.clone() for k, v in model.policy.state_dict().items()}
    torch.set_num_threads(1)
    return buf.getvalue(), weights


def same_weights(loaded: dict) -> None:
    import torch

    want = saved()[1]
    got = loaded["policy.pth"]
    assert list(got) == list(want)
    assert all(torch.equal(got[k], want[k]) for k in want)


@SETTINGS
@given(
    kind=st.sampled_from(["flip", "truncate", "insert", "zero_run"]),
    pos=st.floats(0, 1, allow_nan=False),
    value=st.integers(0, 255),
    length=st.integers(1, 64),
)
def test_bad_inputs__corrupted_model_zip_is_refused_or_reads_intact(kind, pos, value, length):
    raw = bytearray(saved()[0])
    i = int(pos * (len(raw) - 1))
    if kind == "flip":
        raw[i] ^= value or 1
    elif kind == "truncate":
        raw = raw[:i]
    elif kind == "insert":
        raw[i:i] = bytes([value]) * length
    else:
        raw[i : i + length] = bytes(len(raw[i : i + length]))
    path = example_dir() / "fuzz_model.zip"
    path.write_bytes(bytes(raw))
    try:
        loaded = read_weights(path)
    except ModelFileError as exc:
        assert "fuzz_model.zip" in str(exc)
        COUNTS[("read_weights (corrupted model.zip)", kind, "refused")] += 1
        return
    COUNTS[("read_weights (corrupted model.zip)", kind, "accepted")] += 1
    same_weights(loaded)  # every member's CRC is checked: what reads is what was saved


RECORD_KEYS = ("format", "version", "num_timesteps", "sha256", "config_sha256", "finished")


@SETTINGS
@given(key=st.sampled_from(RECORD_KEYS), bad=BAD, drop=st.booleans())
def test_bad_inputs__model_record_fields(key, bad, drop):
    data = saved()[0]
    path = example_dir() / "model.zip"
    path.write_bytes(data)
    doc = {
        "format": "uavthreat-model-record",
        "version": 1,
        "num_timesteps": 512,
        "sha256": hashlib.sha256(data).hexdigest(),
        "config_sha256": config_digest(CONFIG),
        "finished": True,
    }
    category, value = bad
    if drop:
        doc.pop(key)
    else:
        doc[key] = value
    try:
        text = json.dumps(doc)
    except (TypeError, ValueError):  # not JSON at all: written as its repr
        text = repr(doc)
    record_path(path).write_text(text)

    def check(rec: dict) -> None:
        assert type(rec["num_timesteps"]) is int and rec["num_timesteps"] >= 0
        assert rec["sha256"] == hashlib.sha256(data).hexdigest()
        assert rec["config_sha256"] == config_digest(CONFIG)

    outcome(
        "read_record (model records)",
        category if not drop else "missing",
        lambda: read_record(path, data, CONFIG),
        ["model.json"],
        check,
    )


@SETTINGS
@given(content=st.one_of(st.binary(max_size=80), st.sampled_from(["fifo", "dir", "huge"])))
def test_bad_inputs__model_record_files(content):
    data = saved()[0]
    path = example_dir() / "model.zip"
    path.write_bytes(data)
    rec = record_path(path)
    if content == "fifo":
        os.mkfifo(rec)
    elif content == "dir":
        rec.mkdir()
    elif content == "huge":
        rec.write_bytes(b" " * (1 << 17))
    else:
        rec.write_bytes(content)
    outcome(
        "read_record (record files)",
        content if isinstance(content, str) else "bytes",
        lambda: read_record(path, data, CONFIG),
        ["model.json"],
        lambda r: pytest.fail(f"a damaged record was accepted: {r}"),
    )


def test_bad_inputs__zz_model_file_counts():
    """Print what the suite tried (run with -s); the counts go into the README's table."""
    print("\n" + summary())
    path = os.environ.get("UAVTHREAT_BAD_INPUT_COUNTS")
    if path:
        with open(path, "a") as fh:
            fh.write(summary() + "\n")
    assert any(t.startswith("read_") for t, _, _ in COUNTS)
