"""Property-based bad inputs for the run records of the RL benchmark (hypothesis).

A record written by :func:`write_run` and then edited (any field set to a generated wrong
value, or removed), corrupted (bit flips, truncations, inserted bytes) or replaced (a FIFO, a
directory) is never used as it is: :func:`check_run` gives ``(None, why)`` naming what is
wrong, or the record exactly as written; it never raises and never waits. Counted in
``tests.uavthreat_env.bad_inputs_cases.COUNTS``.
"""

from __future__ import annotations

import json
import os
import pathlib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from tests.scratch import example_dir
from tests.uavthreat_env.bad_inputs_cases import BAD, COUNTS, summary
from uavthreat.rlbench.runs import check_run, run_header, write_run
from uavthreat.rlbench.suites import get_suite

SETTINGS = settings(
    max_examples=examples(int(os.environ.get("UAVTHREAT_FUZZ_EXAMPLES", "30"))),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
SUITE = get_suite("smoke")
RECORD = {
    **run_header(SUITE, SUITE.task("tiny"), "random", 0),
    "budget": 0,
    "k": 1,
    "p_success": 0.25,
    "p_all": 0.25,
    "mean_steps": 12.5,
    "episodes": 20,
    "counts": [15, 5],
    "train_seconds": 0.0,
    "eval_seconds": 0.1,
    "learning_curve": [],
}


def written() -> pathlib.Path:
    path = example_dir() / "seed_0.json"
    write_run(path, RECORD)
    return path


def count(target: str, category: str, rec, why: str) -> None:
    if rec is None:
        assert why, "a record refused without a reason"
        COUNTS[(target, category, "refused")] += 1
    else:
        assert rec == RECORD, "an edited record was used"
        COUNTS[(target, category, "accepted")] += 1


@SETTINGS
@given(key=st.sampled_from([*RECORD, "record_sha256"]), bad=BAD, drop=st.booleans())
def test_bad_inputs__edited_run_records_are_not_used(key, bad, drop):
    path = written()
    doc = json.loads(path.read_text())
    category, value = bad
    if drop:
        doc.pop(key)
    else:
        doc[key] = value
    try:
        path.write_text(json.dumps(doc))
    except (TypeError, ValueError):  # not JSON: the file holds its repr
        path.write_text(repr(doc))
    rec, why = check_run(path)
    count("check_run (edited fields)", "missing" if drop else category, rec, why)


@SETTINGS
@given(
    kind=st.sampled_from(["flip", "truncate", "insert", "fifo", "dir"]),
    pos=st.floats(0, 1, allow_nan=False),
    value=st.integers(1, 255),
)
def test_bad_inputs__damaged_run_files_are_not_used(kind, pos, value):
    path = written()
    raw = bytearray(path.read_bytes())
    i = int(pos * (len(raw) - 1))
    path.unlink()
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dir":
        path.mkdir()
    else:
        if kind == "flip":
            raw[i] ^= value
        elif kind == "truncate":
            raw = raw[:i]
        else:
            raw[i:i] = bytes([value])
        path.write_bytes(bytes(raw))
    rec, why = check_run(path)
    count("check_run (damaged files)", kind, rec, why)


def test_bad_inputs__zz_run_record_counts():
    """Print what the suite tried (run with -s); the counts go into the README's table."""
    print("\n" + summary())
    path = os.environ.get("UAVTHREAT_BAD_INPUT_COUNTS")
    if path:
        with open(path, "a") as fh:
            fh.write(summary() + "\n")
    assert any(t.startswith("check_run") for t, _, _ in COUNTS)
