"""Tests of the Ray backend of uavthreat.experiments.sweeps on a local Ray instance (2 CPUs)."""

from __future__ import annotations

import functools
import json
import pathlib
import sys

import ray.cloudpickle
from ray.exceptions import RayTaskError

from uavthreat.cli.parser import main
from uavthreat.experiments import sweeps as sweep
from uavthreat.experiments.sweeps import expand_cells, parse_config, run_cell, run_sweep

# The tasks below run in Ray workers: ship them by value, whatever the workers' sys.path.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])

CONFIG = {
    "scenarios": [
        {"name": "random-areas", "seeds": [0, 1], "params": {"rows": 8, "cols": 8, "k": 3}},
        "tiny",
    ],
    "strategies": ["same", "sequential-penalty", "disjoint"],
    "n_uavs": [2, 3],
    "k": [1, 2],
    "models": ["latent", "independent"],
    "episodes": 400,
    "retries": 1,
}


def counting_task(log_dir: str, cell: sweep.SweepCell) -> dict:
    """run_cell, leaving one file per computation (workers run in parallel: no shared file)."""
    import uuid

    (pathlib.Path(log_dir) / f"{cell.cell_id}.{uuid.uuid4().hex}").write_text("")
    return run_cell(cell)


def flaky_task(state_dir: str, cell: sweep.SweepCell) -> dict:
    """Fails the first attempt of every cell (a transient error), then works."""
    marker = pathlib.Path(state_dir) / cell.cell_id
    if not marker.exists():
        marker.write_text("tried")
        raise RuntimeError(f"transient failure of {cell.cell_id}")
    return run_cell(cell)


def failing_task(bad_strategy: str, cell: sweep.SweepCell) -> dict:
    if cell.strategy == bad_strategy:
        raise RuntimeError("broken evaluator")
    return run_cell(cell)


def computed(log_dir: pathlib.Path) -> list[str]:
    return sorted(p.name.split(".")[0] for p in log_dir.iterdir())


def test_ray_sweep__same_table_as_local(tmp_path, ray_local):
    cfg = parse_config(CONFIG)
    local = run_sweep(cfg, tmp_path / "local", backend="local", figure=False)
    lines = []
    distributed = run_sweep(cfg, tmp_path / "ray", backend="ray", progress=lines.append)
    assert ray_local.is_initialized()  # the caller's instance is left running
    assert local.failures == [] and distributed.failures == []
    assert len(distributed.computed) == len(expand_cells(cfg))
    assert (tmp_path / "local/sweep.csv").read_bytes() == (tmp_path / "ray/sweep.csv").read_bytes()
    # the results came from Ray worker processes, reported as each arrived
    workers = {r["worker"] for r in distributed.records.values()}
    assert workers.isdisjoint({r["worker"] for r in local.records.values()})
    assert sum(x.startswith("[") for x in lines) == len(distributed.computed)
    assert (tmp_path / "ray/sweep.png").stat().st_size > 0


def test_ray_sweep__resume_recomputes_nothing(tmp_path, ray_local):
    full = parse_config(CONFIG)
    part = parse_config({**CONFIG, "models": ["latent"], "n_uavs": [2]})
    log = tmp_path / "log"
    log.mkdir()
    task = functools.partial(counting_task, str(log))
    out = tmp_path / "out"
    first = run_sweep(part, out, backend="ray", task=task, figure=False)
    assert computed(log) == sorted(first.computed)
    second = run_sweep(full, out, backend="ray", task=task, figure=False)
    all_ids = sorted(c.cell_id for c in expand_cells(full))
    assert computed(log) == all_ids  # each cell computed once over the two runs
    assert sorted(second.reused) == sorted(first.computed)
    third = run_sweep(full, out, backend="ray", task=task, figure=False)
    assert third.computed == [] and computed(log) == all_ids
    fresh = run_sweep(full, tmp_path / "fresh", backend="local", figure=False)
    assert (out / "sweep.csv").read_text() == (tmp_path / "fresh/sweep.csv").read_text()
    assert len(fresh.computed) == len(all_ids)


def test_ray_sweep__ray_retries_a_failed_task(tmp_path, ray_local):
    cfg = parse_config({**CONFIG, "models": ["latent"], "retries": 1})
    state = tmp_path / "state"
    state.mkdir()
    res = run_sweep(
        cfg,
        tmp_path / "out",
        backend="ray",
        figure=False,
        task=functools.partial(flaky_task, str(state)),
    )
    assert res.failures == []
    assert len(res.computed) == len(expand_cells(cfg)) == len(list(state.iterdir()))


def test_ray_sweep__failures_after_retries_are_reported(tmp_path, ray_local):
    cfg = parse_config({**CONFIG, "models": ["latent"], "n_uavs": [2], "retries": 2})
    lines = []
    res = run_sweep(
        cfg,
        tmp_path / "out",
        backend="ray",
        figure=False,
        progress=lines.append,
        task=functools.partial(failing_task, "disjoint"),
    )
    bad = [c for c in expand_cells(cfg) if c.strategy == "disjoint"]
    assert sorted(f["cell_id"] for f in res.failures) == sorted(c.cell_id for c in bad)
    assert all(f["attempts"] == 3 and "broken evaluator" in f["error"] for f in res.failures)
    assert all("RuntimeError" in f["error"] for f in res.failures)  # the cause, not the wrapper
    assert sum("FAILED" in x for x in lines) == len(bad)
    on_disk = json.loads((tmp_path / "out/failures.json").read_text())
    assert [f["cell_id"] for f in on_disk] == [f["cell_id"] for f in res.failures]
    # the good cells are kept; the failed ones are not in cells.jsonl, so a rerun retries them
    stored = sweep.read_records(tmp_path / "out/cells.jsonl")
    assert set(stored) == {c.cell_id for c in expand_cells(cfg)} - {c.cell_id for c in bad}


def test_ray_sweep__task_error_type_is_unwrapped(ray_local):
    # failure_record reports the task's own exception, not Ray's wrapper around it
    cell = expand_cells(parse_config(CONFIG))[0]
    try:
        ray.get(ray.remote(max_retries=0)(failing_task).remote(cell.strategy, cell))
    except RayTaskError as exc:
        fail = sweep.failure_record(cell, exc, 1)
    assert fail["error"] == "RuntimeError: broken evaluator"


def test_ray_sweep__cli_yaml_on_ray_and_local(tmp_path, ray_local, capsys):
    yaml_text = """
scenarios:
  - {name: random-areas, seeds: [0, 1], params: {rows: 8, cols: 8, k: 3}}
  - tiny
strategies: [same, disjoint]
n_uavs: [2]
k: [1, 2]
episodes: 300
"""
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml_text)
    n = len(expand_cells(sweep.load_config(path)))
    assert n == 3 * 2 * 2
    # no --local, no --address: Ray (here the session's instance, already initialised)
    assert main(["sweep", "--config", str(path), "--out", str(tmp_path / "ray"), "--quiet"]) == 0
    assert f"{n} cells computed" in capsys.readouterr().out
    assert (
        main(["sweep", "--config", str(path), "--local", "--out", str(tmp_path / "loc"), "--quiet"])
        == 0
    )
    assert (tmp_path / "ray/sweep.csv").read_bytes() == (tmp_path / "loc/sweep.csv").read_bytes()


def test_ray_sweep__package_imports_no_ray():
    # Ray is installed here; still, importing the packages and building the CLI must not load it.
    import subprocess

    code = (
        "import sys, uavthreat_env, planners, baselines, uavthreat.experiments.sweeps, baselines.training.rllib_engine\n"
        "from uavthreat.cli.parser import build_parser\n"
        "build_parser()\n"
        "print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ------------------------------------------------------------------- connection faults
ROOT = pathlib.Path(__file__).resolve().parents[2]


def run_cli_process(args: list[str], timeout: float) -> tuple[int, str, float]:
    """``uavthreat ARGS`` in a fresh process (no Ray instance of this session): code, stderr."""
    import os
    import subprocess
    import time

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "uavthreat", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=env,
    )
    return proc.returncode, proc.stderr, time.monotonic() - t0


def tiny_config(tmp_path) -> str:
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"scenarios": ["tiny"], "n_uavs": 1, "strategies": ["same"]}))
    return str(path)


def test_ray_sweep__closed_port_is_refused_at_once(tmp_path):
    import socket

    with socket.socket() as s:  # a loopback port that nothing listens on any more
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    args = ["sweep", "--config", tiny_config(tmp_path), "--address", f"127.0.0.1:{port}"]
    args += ["--connect-timeout", "2", "--quiet", "--out", str(tmp_path / "o")]
    code, err, _ = run_cli_process(args, timeout=120)
    assert code == 2 and "Traceback" not in err
    assert f"cannot reach the Ray cluster at --address '127.0.0.1:{port}'" in err.splitlines()[-1]
    assert not (tmp_path / "o" / "sweep.csv").exists()  # nothing written: no empty table


def test_ray_sweep__a_cluster_that_does_not_answer_times_out(tmp_path):
    import socket

    with socket.socket() as silent:  # accepts connections, never speaks Ray's protocol
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)
        port = silent.getsockname()[1]
        args = ["sweep", "--config", tiny_config(tmp_path), "--address", f"127.0.0.1:{port}"]
        args += ["--connect-timeout", "3", "--quiet", "--out", str(tmp_path / "o")]
        code, err, seconds = run_cli_process(args, timeout=150)
    last = err.strip().splitlines()[-1]
    assert code == 2 and "Traceback" not in err
    assert "did not connect" in last and "within 3 s (--connect-timeout)" in last
    assert seconds < 100  # ray.init alone waits for ever; the probe gives up after 3 s
    assert not (tmp_path / "o" / "sweep.csv").exists()


# --------------------------------------------------------- the YAML config reader
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from tests.fuzzing import examples  # noqa: E402

YAML_LEAF = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 40),
    st.integers(min_value=2**64, max_value=2**100),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.dates(),
    st.binary(max_size=6),
)
YAML_VALUE = st.recursive(
    YAML_LEAF, lambda v: st.one_of(st.lists(v, max_size=3), st.dictionaries(st.text(max_size=5), v, max_size=3)), max_leaves=8
)  # fmt: skip
YAML_KEYS = st.sampled_from(
    ["scenarios", "strategies", "n_uavs", "k", "models", "episodes", "c", "seed", "retries", "zz"]
)
YAML_TEXT = st.one_of(
    st.dictionaries(YAML_KEYS, YAML_VALUE, max_size=5),
    YAML_VALUE,
).map(lambda v: __import__("yaml").safe_dump(v, allow_unicode=True))
BROKEN_YAML = st.one_of(
    st.text(alphabet="[]{}:,-&*!|>'\"%@` \n\tab1", max_size=40),
    st.integers(10, 40000).map(lambda d: "scenarios: " + "[" * d),
    st.integers(10, 40000).map(lambda d: "scenarios: " + "[" * d + "]" * d),
    st.just("a: &x [*x]\n"),
    st.just("? [a, b]\n: 1\n"),
    st.just("scenarios: !!python/object:os.system [ls]\n"),
)


def fake_cell(cell):
    return {"cell_id": cell.cell_id, "index": cell.index, **cell.spec(), "status": "ok",
            "note": "", "exact": None, "monte_carlo": None}  # fmt: skip


@settings(
    max_examples=examples(60),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(text=st.one_of(YAML_TEXT, BROKEN_YAML), latin=st.booleans())
def test_ray_sweep__yaml_config_reader_refuses_bad_input(tmp_path_factory, monkeypatch, capsys, text, latin):  # fmt: skip
    import tempfile

    monkeypatch.setattr(sweep.runners, "run_cell", fake_cell)
    tmp = pathlib.Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()))
    path = tmp / "sweep.yaml"
    path.write_bytes(text.encode("utf-8") + (b"\n# caf\xe9\n" if latin else b""))
    out = tmp / "o"
    code = main(["sweep", "--config", str(path), "--local", "--quiet", "--no-figure", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code in (0, 2), err
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("uavthreat: error: ")
        assert str(path) in lines[0] or "config" in lines[0] or "scenario" in lines[0]
    if latin:
        assert code == 2 and "not UTF-8" in err
    if code == 0:
        assert (out / "sweep.csv").is_file()
