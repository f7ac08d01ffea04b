"""Fault injection for ``uavthreat sweep --local --workers N`` and for ``uavthreat compare``.

A worker process that dies mid-sweep (``os._exit``) is replaced and its cells run again; a
main process killed with SIGKILL takes its workers with it; a ``compare`` killed while it
computes or while it writes leaves each output complete or absent.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

from uavthreat.experiments import sweeps as sweep
from uavthreat.experiments.sweeps import expand_cells, parse_config, run_sweep
from uavthreat.experiments.sweeps.runners import WorkerDiedError

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = {
    "scenarios": [{"name": "random-areas", "seeds": [0, 1, 2], "params": {"rows": 6, "cols": 6}}],
    "strategies": ["same", "disjoint"],
    "n_uavs": [1, 2],
    "k": [1],
    "episodes": 0,
    "retries": 2,
}


def fake_record(cell: sweep.SweepCell) -> dict:
    """A finished record without evaluating (the faults, not the maths, are under test)."""
    return {
        "cell_id": cell.cell_id,
        "index": cell.index,
        **cell.spec(),
        "status": "ok",
        "note": "",
        "exact": None,
        "monte_carlo": None,
        "worker": os.getpid(),
    }


def dies_once_task(state_dir: str, victim: int, cell: sweep.SweepCell) -> dict:
    """Kills its worker process the first time it runs cell ``victim``."""
    marker = pathlib.Path(state_dir) / "died"
    if cell.index == victim and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(3)
    return fake_record(cell)


def always_dies_task(victim: int, cell: sweep.SweepCell) -> dict:
    """Kills its worker every time it runs cell ``victim``; logs every other cell."""
    if cell.index == victim:
        os._exit(4)
    time.sleep(0.05)  # overlap the cells, so that the victim dies beside others
    return fake_record(cell)


def sleepy_task(pid_dir: str, cell: sweep.SweepCell) -> dict:
    """Records its worker's pid, then sleeps (the main process is killed meanwhile)."""
    (pathlib.Path(pid_dir) / str(os.getpid())).write_text("")
    time.sleep(120)
    return fake_record(cell)


def interrupts_the_idle_worker(state_dir: str, cell: sweep.SweepCell) -> dict:
    """Cell 0 ends once cell 1 runs (so two workers); cell 1 then sends SIGINT to cell 0's
    worker, idle by then, as Ctrl-C or ``kill -INT`` would."""
    state = pathlib.Path(state_dir)
    deadline = time.monotonic() + 60
    if cell.index == 0:
        (state / "pid0").write_text(str(os.getpid()))
        while not (state / "started1").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        return fake_record(cell)
    if (state / "sent").exists():  # this cell's second attempt, in a new pool
        return fake_record(cell)
    (state / "started1").write_text("")
    while not (state / "pid0").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    pid = int((state / "pid0").read_text())
    time.sleep(0.8)  # cell 0 has returned: its worker waits for work
    if pid != os.getpid():
        os.kill(pid, signal.SIGINT)
        (state / "sent").write_text("")
    time.sleep(1.0)  # the pool sees its worker gone while this cell runs
    return fake_record(cell)


# -------------------------------------------------------------------- dying workers
def test_sweep_faults__a_worker_that_dies_once_loses_no_cell(tmp_path):
    cfg = parse_config(CONFIG)
    n = len(expand_cells(cfg))
    task = functools.partial(dies_once_task, str(tmp_path), 3)
    lines: list[str] = []
    res = run_sweep(
        cfg, tmp_path / "out", backend="local", workers=2, task=task, figure=False,
        progress=lines.append,
    )  # fmt: skip
    assert (tmp_path / "died").exists()  # the fault was injected
    assert res.failures == [] and len(res.computed) == n
    died = [x for x in lines if "a worker process died" in x]
    assert len(died) == 1 and "again" in died[0]  # one line says so
    stored = [json.loads(x) for x in (tmp_path / "out/cells.jsonl").read_text().splitlines()]
    assert sorted(r["index"] for r in stored) == list(range(n))  # every cell, once
    rows = list(csv.DictReader((tmp_path / "out/sweep.csv").open()))
    assert len(rows) == n and {r["status"] for r in rows} == {"ok"}
    dead = int((tmp_path / "died").read_text())
    victim = next(r for r in stored if r["index"] == 3)
    assert victim["worker"] != dead  # the lost cell was run again by a new worker


def test_sweep_faults__a_cell_that_always_kills_its_worker_fails_alone(tmp_path):
    cfg = parse_config({**CONFIG, "retries": 1})
    n = len(expand_cells(cfg))
    res = run_sweep(
        cfg, tmp_path / "out", backend="local", workers=2, figure=False,
        task=functools.partial(always_dies_task, 2),
    )  # fmt: skip
    # the culprit is found (run alone) and counted; the cells beside it are not blamed
    assert [f["index"] for f in res.failures] == [2]
    assert res.failures[0]["attempts"] == 2
    assert WorkerDiedError.__name__ in res.failures[0]["error"]
    assert len(res.computed) == n - 1
    assert json.loads((tmp_path / "out/failures.json").read_text()) == res.failures


def test_sweep_faults__a_worker_interrupted_while_idle_leaves_one_line_no_traceback(
    tmp_path, capfd
):
    cfg = parse_config({"scenarios": ["tiny"], "strategies": ["same", "disjoint"], "n_uavs": 1,
                        "episodes": 0, "retries": 1})  # fmt: skip
    state = tmp_path / "state"
    state.mkdir()
    lines: list[str] = []
    res = run_sweep(
        cfg, tmp_path / "out", backend="local", workers=2, figure=False, progress=lines.append,
        task=functools.partial(interrupts_the_idle_worker, str(state)),
    )  # fmt: skip
    err = capfd.readouterr().err  # the workers' own output too: they write to this fd 2
    assert len(res.computed) == 2 and res.failures == []
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert len([x for x in lines if "a worker process died" in x]) == 1, lines


def _alive(pid: int) -> bool:
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has exited (its new parent may not reap it)


def test_sweep_faults__killing_the_main_process_ends_its_workers(tmp_path):
    pid_dir = tmp_path / "pids"
    pid_dir.mkdir()
    script = (
        "import functools, sys\n"
        "from uavthreat.experiments.sweeps import parse_config, run_sweep\n"
        "from tests.uavthreat.experiments.test_sweep_faults import CONFIG, sleepy_task\n"
        "run_sweep(parse_config(CONFIG), sys.argv[1], backend='local', workers=2,\n"
        "          task=functools.partial(sleepy_task, sys.argv[2]), figure=False)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    main = subprocess.Popen(
        [sys.executable, "-c", script, str(tmp_path / "out"), str(pid_dir)], cwd=ROOT, env=env
    )
    try:
        deadline = time.monotonic() + 180
        while len(list(pid_dir.iterdir())) < 2:
            assert main.poll() is None, "the sweep ended before its workers started"
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.2)
    finally:
        main.send_signal(signal.SIGKILL)
        main.wait()
    workers = [int(p.name) for p in pid_dir.iterdir()]
    deadline = time.monotonic() + 15
    while any(map(_alive, workers)) and time.monotonic() < deadline:
        time.sleep(0.2)
    survivors = [p for p in workers if _alive(p)]
    for p in survivors:  # do not leave them behind if the test fails
        os.kill(p, signal.SIGKILL)
    assert survivors == []


# --------------------------------------------------------------- killed compare runs
OUTPUTS = ("compare.csv", "compare.json", "compare.png")

SLOW_FIGURE = """
import pathlib, sys, time
import matplotlib.figure

def slow_savefig(self, fname, *args, **kwargs):
    # half a PNG, then the kill arrives while the file is being written
    fname.write(b"\\x89PNG\\r\\n\\x1a\\n half")
    fname.flush()
    pathlib.Path(sys.argv[1]).write_text("writing")
    time.sleep(120)

matplotlib.figure.Figure.savefig = slow_savefig
from uavthreat.cli.parser import main
sys.exit(main(sys.argv[2:]))
"""


def _kill_when(proc: subprocess.Popen, ready, timeout: float = 180) -> None:
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            assert proc.poll() is None, f"compare ended (code {proc.returncode}) before the kill"
            assert time.monotonic() < deadline, "compare did not reach the kill point"
            time.sleep(0.1)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()


def _visible(out: pathlib.Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if not p.name.startswith("."))


def test_compare_faults__killed_while_computing_writes_nothing(tmp_path):
    out = tmp_path / "out"
    argv = ["compare", "--scenario", "tiny", "--n-uavs", "2", "--episodes", "200000000"]
    argv += ["--chunk-size", "1000", "--no-progress", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "uavthreat", *argv], cwd=ROOT, env=env)
    started = []

    def computing() -> bool:  # the output directory exists once the run has begun
        if out.is_dir():
            started.append(time.monotonic())
        return bool(started) and time.monotonic() - started[0] > 3.0

    _kill_when(proc, computing)
    assert _visible(out) == []  # no output, complete or not
    assert not any(out.iterdir())  # and no temporary file either: nothing was being written


def test_compare_faults__killed_while_writing_leaves_complete_files_only(tmp_path):
    out = tmp_path / "out"
    flag = tmp_path / "writing"
    argv = ["compare", "--scenario", "tiny", "--n-uavs", "2", "--episodes", "50"]
    argv += ["--strategies", "same", "disjoint", "--no-progress", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", SLOW_FIGURE, str(flag), *argv], cwd=ROOT, env=env
    )
    _kill_when(proc, flag.exists)
    files = _visible(out)
    assert "compare.png" not in files  # the half-written figure never took its name
    assert set(files) <= set(OUTPUTS)
    for name in files:  # what is there is complete
        if name == "compare.csv":
            rows = list(csv.DictReader((out / name).open()))
            assert [r["strategy"] for r in rows] == ["same", "disjoint"]
        if name == "compare.json":
            data = json.loads((out / name).read_text())
            assert [s["strategy"] for s in data["strategies"]] == ["same", "disjoint"]
    hidden = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert all(h.startswith(".compare.png.") and h.endswith(".tmp") for h in hidden)
