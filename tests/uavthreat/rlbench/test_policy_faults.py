"""Faults of ``benchmark-rl --suite``: user policies that raise, exit, die or hang; huge
``--seeds``; run records edited by hand.

A user policy's runs are made in a child process (``uavthreat.rlbench.policy_worker``): each
fault is a failed run, reported in one line, kept out of the scores, listed in
``failures.json`` and run again next time; the command exits 1 and writes complete outputs.
The benchmarks here fly the ``smoke`` suite's ``tiny`` task with one seed.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import time

import pytest

from uavthreat.cli.parser import main
from uavthreat.rlbench import run_benchmark

MODULE = pathlib.Path(__file__).with_name("faulty_policies.py")


@pytest.fixture(scope="module")
def normalised(tmp_path_factory):
    """A benchmark directory with the reference of ``tiny`` and one run of ``random``."""
    out = tmp_path_factory.mktemp("faults") / "bench"
    run_benchmark("smoke", ["random"], 1, out, tasks=["tiny"], figures=False)
    return out


@pytest.fixture
def bench(normalised, tmp_path):
    copy = tmp_path / "bench"
    shutil.copytree(normalised, copy)
    return copy


def run_cli(capsys, out, *extra):
    argv = ["benchmark-rl", "--suite", "smoke", "--tasks", "tiny", "--seeds", "1", "--no-figures"]
    code = main([*argv, "--out", str(out), *map(str, extra)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_failed_runs(out, code, err, expected):
    """Exit 1; one FAILED line per ``{name: [words]}`` of ``expected``; complete outputs where
    those runs are recorded and listed but not scored."""
    assert code == 1, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert lines[-1].startswith(f"uavthreat: {len(expected)} run(s) of --policy failed"), err
    doc = json.loads((out / "results.json").read_text())
    failures = {f["agent"]: f for f in json.loads((out / "failures.json").read_text())}
    assert sorted(failures) == sorted(expected) and "random" in doc["agents"]
    for name, words in expected.items():
        failed = [x for x in lines if x.startswith(f"FAILED {name} on tiny, seed 0: ")]
        assert len(failed) == 1 and all(w in failed[0] for w in words), err
        assert name not in doc["agents"] and failures[name]["task"] == "tiny"
        record = json.loads((out / "runs" / name / "tiny" / "seed_0.json").read_text())
        assert record["failed"] == failures[name]["error"]


def test_policy_faults__a_policy_that_raises_exits_or_dies_is_a_failed_run(bench, capsys):
    expected = {
        "raises": ["the policy raised RuntimeError: boom in predict"],
        "exits": ["the policy raised SystemExit: 0"],
        "dies": ["the process running the policy ended", "exit code 3"],
    }
    factories = {"raises": "raising", "exits": "exiting", "dies": "dying"}
    argv = [x for n, f in factories.items() for x in ("--policy", f"{MODULE}:{f}", "--name", n)]
    code, _, err = run_cli(capsys, bench, *argv)
    assert_failed_runs(bench, code, err, expected)


def test_policy_faults__a_policy_that_hangs_is_ended_after_the_run_timeout(bench, capsys):
    t0 = time.monotonic()
    code, _, err = run_cli(
        capsys, bench, "--policy", f"{MODULE}:hanging", "--name", "slow", "--run-timeout", "2"
    )
    assert_failed_runs(bench, code, err, {"slow": ["did not finish within 2 s", "--run-timeout"]})
    assert time.monotonic() - t0 < 60


def test_policy_faults__a_failed_run_is_run_again_next_time(bench, capsys, tmp_path, monkeypatch):
    marker = tmp_path / "ready"
    monkeypatch.setenv("UAVTHREAT_TEST_FLAKY", str(marker))
    spec = ["--policy", f"{MODULE}:flaky", "--name", "flaky"]
    code, _, err = run_cli(capsys, bench, *spec)
    assert_failed_runs(bench, code, err, {"flaky": ["RuntimeError: not yet"]})
    marker.write_text("")
    code, out, err = run_cli(capsys, bench, *spec)
    assert code == 0, err
    assert "a failed run: running it again" in out
    assert "flaky" in json.loads((bench / "results.json").read_text())["agents"]
    assert json.loads((bench / "failures.json").read_text()) == []


def test_policy_faults__a_module_that_fails_at_import_is_refused(tmp_path, capsys):
    module = tmp_path / "broken_policy.py"
    module.write_text("raise SystemExit(0)\n")
    out = tmp_path / "o"
    code, _, err = run_cli(capsys, out, "--policy", f"{module}:make", "--name", "broken")
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith("uavthreat: error: --policy") and "importing it raised SystemExit" in err
    assert not out.exists()


def test_policy_faults__seeds_are_bounded(tmp_path, capsys):
    out = tmp_path / "o"
    t0 = time.monotonic()
    code, _, err = run_cli(capsys, out, "--agents", "random", "--seeds", "1000000000")
    assert time.monotonic() - t0 < 10
    assert code == 2 and err.count("\n") == 1 and "--seeds 1000000000" in err and "1000" in err
    assert not out.exists()


def test_policy_faults__an_edited_run_record_is_run_again(bench, capsys):
    path = bench / "runs" / "random" / "tiny" / "seed_0.json"
    record = json.loads(path.read_text())
    true_p = record["p_success"]
    path.write_text(json.dumps({**record, "p_success": 0.99}))  # edited by hand
    code, out, err = run_cli(capsys, bench, "--agents", "random")
    assert code == 0, err
    assert f"{path}: its content does not match its record_sha256" in out
    assert "1 runs to do" in out
    assert json.loads(path.read_text())["p_success"] == true_p
    doc = json.loads((bench / "results.json").read_text())
    assert doc["agents"]["random"]["tasks"]["tiny"]["p_success"] == true_p


def test_policy_faults__an_edited_reference_is_computed_again(bench, capsys):
    path = bench / "reference" / "tiny.json"
    record = json.loads(path.read_text())
    path.write_text(json.dumps({**record, "p_success": 0.5}))
    code, out, err = run_cli(capsys, bench, "--agents", "random")
    assert code == 0, err
    assert f"{path}: its content does not match its record_sha256" in out
    assert json.loads(path.read_text())["p_success"] == record["p_success"]


def test_policy_faults__a_fifo_in_place_of_a_run_record_is_run_again(bench, capsys):
    path = bench / "runs" / "random" / "tiny" / "seed_0.json"
    path.unlink()
    os.mkfifo(path)
    code, out, err = run_cli(capsys, bench, "--agents", "random")
    assert code == 0, err
    assert f"{path}: not a run record" in out and "not a regular file" in out
    assert json.loads(path.read_text())["agent"] == "random"
