"""Tests of uavthreat.experiments.sweeps without Ray: config, cells, --local execution, resume, failures.

The Ray backend is tested in tests/ray/test_ray_sweep.py (run in .venv-ray by `make test-ray`).
"""

from __future__ import annotations

import csv
import functools
import json
import sys

import numpy as np
import pytest

from planners.team.strategies import team_paths
from uavthreat.cli.parser import main
from uavthreat.experiments import sweeps as sweep
from uavthreat.experiments.sweeps import (
    SweepConfigError,
    expand_cells,
    load_config,
    parse_config,
    read_records,
    run_cell,
    run_sweep,
)
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.evaluation import exact_outcome, monte_carlo
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import make_scenario, save_scenario

SMALL = {
    "scenarios": [
        {"name": "random-areas", "seeds": [0, 1], "params": {"rows": 8, "cols": 8, "k": 3}},
        "tiny",
    ],
    "strategies": ["same", "disjoint"],
    "n_uavs": [1, 2],
    "k": [1, 2],
    "models": ["latent", "independent"],
    "episodes": 300,
    "retries": 1,
}


def small(**changes) -> sweep.SweepConfig:
    return parse_config({**SMALL, **changes})


def read_csv(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# ------------------------------------------------------------------- tasks for tests
def counting_task(log_path: str, cell: sweep.SweepCell) -> dict:
    """run_cell, logging the id of every cell it computes (one line each)."""
    with open(log_path, "a") as fh:
        fh.write(cell.cell_id + "\n")
    return run_cell(cell)


def flaky_task(state_dir: str, cell: sweep.SweepCell) -> dict:
    """Fails the first attempt of every cell, then works (a transient error)."""
    import pathlib

    marker = pathlib.Path(state_dir) / cell.cell_id
    if not marker.exists():
        marker.write_text("tried")
        raise RuntimeError(f"transient failure of {cell.cell_id}")
    return run_cell(cell)


def failing_task(bad_strategy: str, cell: sweep.SweepCell) -> dict:
    """Always fails for cells of ``bad_strategy``."""
    if cell.strategy == bad_strategy:
        raise RuntimeError("broken evaluator")
    return run_cell(cell)


def computed(log_path) -> list[str]:
    try:
        return open(log_path).read().split()
    except FileNotFoundError:
        return []


# ------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    "changes, words",
    [
        ({"bogus": 1}, ["unknown key", "bogus"]),
        ({"strategies": ["fastest"]}, ["strategies", "fastest"]),
        ({"models": ["gaussian"]}, ["models", "gaussian"]),
        ({"n_uavs": [0]}, ["n_uavs", "0"]),
        ({"n_uavs": []}, ["n_uavs", "empty"]),
        ({"episodes": -5}, ["episodes", "-5"]),
        ({"k": 1.5}, ["'k'", "1.5"]),
        ({"c": -1}, ["'c'", "-1"]),
        ({"seed": [1, 2]}, ["seed", "list"]),
        ({"scenarios": ["atlantis"]}, ["atlantis", "paper"]),
        ({"scenarios": [{"name": "tiny", "colour": 1}]}, ["colour"]),
        ({"scenarios": [{"name": "random-areas", "params": {"seed": 3}}]}, ["seed", "seeds"]),
        ({"scenarios": [{"name": "random-areas", "params": {"model": "latent"}}]}, ["models"]),
        ({"scenarios": [{"name": "random-areas", "seeds": [-1]}]}, ["seeds", "-1"]),
        ({"scenarios": [{"name": "x.npz", "seeds": [1]}]}, ["x.npz", "no seeds"]),
        ({"scenarios": [42]}, ["scenarios[0]", "42"]),
        ({"scenarios": ["tiny", "tiny"]}, ["twice"]),
    ],
)
def test_sweep__config_errors(changes, words):
    with pytest.raises(SweepConfigError) as info:
        expand_cells(parse_config({**SMALL, **changes}))
    for w in words:
        assert w in str(info.value)


def test_sweep__config_not_a_mapping_and_no_scenarios():
    with pytest.raises(SweepConfigError, match="not a mapping"):
        parse_config([1, 2])
    with pytest.raises(SweepConfigError, match="no 'scenarios'"):
        parse_config({"n_uavs": 2})


def test_sweep__yaml_without_pyyaml_is_a_clear_error(tmp_path, monkeypatch):
    path = tmp_path / "s.yaml"
    path.write_text("scenarios: [tiny]\n")
    monkeypatch.setitem(sys.modules, "yaml", None)  # import yaml now raises ImportError
    with pytest.raises(SweepConfigError, match="PyYAML") as info:
        load_config(path)
    assert ".json" in str(info.value)
    jpath = tmp_path / "s.json"
    jpath.write_text(json.dumps({"scenarios": ["tiny"], "n_uavs": 2}))
    assert load_config(jpath).n_uavs == (2,)


def test_sweep__config_file_errors(tmp_path):
    with pytest.raises(SweepConfigError, match="not a file"):
        load_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.json"
    bad.write_text("{scenarios: ")
    with pytest.raises(SweepConfigError, match="not valid JSON"):
        load_config(bad)


def test_sweep__config_defaults():
    cfg = parse_config({"scenarios": ["paper"], "model": "independent"})
    assert cfg.models == ("independent",)
    assert cfg.strategies == ("same", "sequential-penalty", "disjoint", "optimize")
    assert cfg.c == sweep.DEFAULT_C and cfg.retries == 2 and cfg.seed == 0


# -------------------------------------------------------------------------- cells
def test_sweep__expand_cells_grid_and_seeds():
    cfg = small()
    cells = expand_cells(cfg)
    # 3 maps x 2 models x (m, k) in {(1,1), (2,1), (2,2)} x 2 strategies
    assert len(cells) == 3 * 2 * 3 * 2
    assert all(c.k <= c.n_uavs for c in cells)
    assert [c.index for c in cells] == list(range(len(cells)))
    ids = [c.cell_id for c in cells]
    assert len(set(ids)) == len(ids)
    assert ids == [c.cell_id for c in expand_cells(small())]  # stable across parses
    # the two strategies of one map and setting share one Monte Carlo stream ...
    for a, b in zip(cells[::2], cells[1::2], strict=True):
        assert (a.strategy, b.strategy) == ("same", "disjoint")
        assert a.mc_seed == b.mc_seed
    # ... and maps, models and team sizes differ
    assert len({(c.map_label, c.model, c.n_uavs, c.k) for c in cells}) == len(cells) // 2
    # (m, k) = (2, 1) and (2, 2) share a stream too: 3 maps x 2 models x 2 team sizes
    assert len({c.mc_seed for c in cells}) == 12
    # the grid order of a config does not depend on the order of the other keys
    swapped = expand_cells(parse_config({**SMALL, "models": ["independent", "latent"]}))
    assert {c.cell_id: c.mc_seed for c in swapped} == {c.cell_id: c.mc_seed for c in cells}
    # another base seed changes every Monte Carlo seed
    other = expand_cells(small(seed=7))
    assert not {c.mc_seed for c in other} & {c.mc_seed for c in cells}


def test_sweep__run_cell_is_the_existing_evaluation():
    cell = next(
        c
        for c in expand_cells(small())
        if c.scenario == "random-areas" and c.strategy == "disjoint" and c.n_uavs == 2
    )
    rec = run_cell(cell)
    assert rec["status"] == "ok" and rec["cell_id"] == cell.cell_id
    sc = make_scenario("random-areas", rows=8, cols=8, k=3, seed=cell.map_seed, model=cell.model)
    paths = team_paths(sc.risk, sc.origin, sc.target, 2, "disjoint", c=cell.c, k=cell.k)
    assert rec["paths"] == [p.cells.tolist() for p in paths]
    np.testing.assert_allclose(rec["exact"]["distribution"], exact_outcome(sc.risk, paths))
    mc = monte_carlo(sc, paths, cell.episodes, seed=cell.mc_seed, chunk_size=cell.chunk_size)
    assert rec["monte_carlo"]["counts"] == mc.counts.tolist()
    assert rec["monte_carlo"]["episodes"] == 300


@pytest.fixture
def corridor_file(tmp_path):
    """A 1 x 5 corridor: one route only, so 'disjoint' for 2 UAVs has no paths."""
    grid = SquareGrid(1, 5, connectivity=8)
    risk = RiskMap.from_kill_probability(grid, [[0.0, 0.1, 0.2, 0.1, 0.0]], "latent")
    path = tmp_path / "corridor.npz"
    save_scenario(Scenario(grid, risk, (0, 0), (0, 4), name="corridor"), path)
    return str(path)


def test_sweep__no_paths_is_a_result_not_a_failure(tmp_path, corridor_file):
    cfg = parse_config(
        {
            "scenarios": [corridor_file],
            "strategies": ["same", "disjoint"],
            "n_uavs": 2,
            "episodes": 200,
        }
    )
    log = tmp_path / "log"
    res = run_sweep(
        cfg,
        tmp_path / "out",
        backend="local",
        figure=False,
        task=functools.partial(counting_task, str(log)),
    )
    assert res.failures == []
    statuses = {
        r["strategy"]: (r["status"], r["note"]) for r in read_csv(tmp_path / "out/sweep.csv")
    }
    assert statuses["same"][0] == "ok"
    assert statuses["disjoint"][0] == "no-paths" and "disjoint" in statuses["disjoint"][1]
    # exact P(2 arrive) of the corridor under the latent model: prod(1 - P(S))
    same = next(r for r in read_csv(tmp_path / "out/sweep.csv") if r["strategy"] == "same")
    assert float(same["P(all) exact"]) == pytest.approx(0.9 * 0.8 * 0.9)
    run_sweep(
        cfg,
        tmp_path / "out",
        backend="local",
        figure=False,
        task=functools.partial(counting_task, str(log)),
    )
    assert len(computed(log)) == 2  # nothing recomputed, the no-paths cell included


def test_sweep__npz_model_mismatch_is_refused_before_the_sweep(tmp_path, corridor_file):
    cfg = parse_config(
        {
            "scenarios": [corridor_file],
            "strategies": ["same"],
            "n_uavs": 1,
            "models": ["independent"],
            "episodes": 10,
            "retries": 0,
        }
    )
    with pytest.raises(SweepConfigError, match=r"scenario file .*corridor.*model 'latent'"):
        run_sweep(cfg, tmp_path / "out", backend="local", figure=False)
    assert not (tmp_path / "out" / "cells.jsonl").exists()


@pytest.mark.parametrize("kind", ["missing", "garbage", "directory"])
def test_sweep__a_scenario_file_that_does_not_load_is_refused_before_any_cell(
    tmp_path, capsys, corridor_file, kind
):
    bad = tmp_path / f"{kind}.npz"
    if kind == "garbage":
        bad.write_bytes(b"PK\x03\x04 not a scenario")
    elif kind == "directory":
        bad.mkdir()
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"scenarios": [corridor_file, str(bad)], "n_uavs": 1,
                                "strategies": ["same"], "episodes": 10, "retries": 2}))  # fmt: skip
    out = tmp_path / "out"
    code = main(["sweep", "--config", str(path), "--local", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("uavthreat: error: ") and err.count("\n") == 1, err
    assert f"scenario file {bad}" in err
    assert not (out / "cells.jsonl").exists() and not (out / "sweep.csv").exists()


# ---------------------------------------------------------------- execution, resume
def test_sweep__resume_computes_only_missing_cells(tmp_path):
    full = small()
    part = parse_config(
        {**SMALL, "scenarios": [{**SMALL["scenarios"][0], "seeds": [0]}]}
    )  # one map of the three
    log = tmp_path / "log"
    task = functools.partial(counting_task, str(log))
    out = tmp_path / "out"
    first = run_sweep(part, out, backend="local", task=task, figure=False)
    n_part = len(expand_cells(part))
    assert len(first.computed) == n_part == len(computed(log))
    second = run_sweep(full, out, backend="local", task=task, figure=False)
    all_ids = [c.cell_id for c in expand_cells(full)]
    assert sorted(second.reused) == sorted(first.computed)
    assert sorted(second.computed) == sorted(set(all_ids) - set(first.computed))
    assert len(computed(log)) == len(all_ids)  # every cell computed exactly once in all
    # the resumed table is the table of one fresh run over the whole grid
    fresh = run_sweep(full, tmp_path / "fresh", backend="local", figure=False)
    assert (out / "sweep.csv").read_text() == (tmp_path / "fresh/sweep.csv").read_text()
    assert len(fresh.computed) == len(all_ids)
    assert [r["cell_id"] for r in read_csv(out / "sweep.csv")] == all_ids


def test_sweep__interrupted_sweep_resumes_where_it_stopped(tmp_path):
    cfg = small()
    out = tmp_path / "out"
    log = tmp_path / "log"
    task = functools.partial(counting_task, str(log))
    seen = []

    def interrupt_after_three(line: str) -> None:
        if line.startswith("["):
            seen.append(line)
            if len(seen) == 3:
                raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(cfg, out, backend="local", task=task, progress=interrupt_after_three)
    assert len(read_records(out / "cells.jsonl")) == 3
    assert len(read_csv(out / "sweep.csv")) == 3  # the table of what was known
    # a crash in the middle of an append leaves a torn last line: dropped, then recomputed
    with open(out / "cells.jsonl", "ab") as fh:
        fh.write(b'{"cell_id": "torn", "sta')
    res = run_sweep(cfg, out, backend="local", task=task, figure=False)
    n = len(expand_cells(cfg))
    assert len(res.reused) == 3 and len(res.computed) == n - 3
    assert len(computed(log)) == n
    lines = (out / "cells.jsonl").read_bytes().split(b"\n")
    assert lines[-1] == b"" and all(json.loads(x) for x in lines[:-1])
    assert len(lines) - 1 == n


def test_sweep__corrupt_record_file_is_an_error(tmp_path):
    path = tmp_path / "cells.jsonl"
    path.write_text('{"cell_id": "a"}\nnot json\n{"cell_id": "b"}\n')
    with pytest.raises(ValueError, match="line 2"):
        read_records(path)


def test_sweep__transient_failures_are_retried(tmp_path):
    cfg = small(retries=1)
    state = tmp_path / "state"
    state.mkdir()
    lines = []
    res = run_sweep(
        cfg,
        tmp_path / "out",
        backend="local",
        figure=False,
        task=functools.partial(flaky_task, str(state)),
        progress=lines.append,
    )
    assert res.failures == []
    assert len(res.computed) == len(expand_cells(cfg)) == len(list(state.iterdir()))
    assert not any("FAILED" in x for x in lines)


def test_sweep__failed_cells_are_reported_and_retried_next_run(tmp_path):
    cfg = small(retries=2)
    out = tmp_path / "out"
    lines = []
    res = run_sweep(
        cfg,
        out,
        backend="local",
        figure=True,
        progress=lines.append,
        task=functools.partial(failing_task, "disjoint"),
    )
    n_bad = sum(c.strategy == "disjoint" for c in expand_cells(cfg))
    assert len(res.failures) == n_bad
    assert all(f["attempts"] == 3 and "broken evaluator" in f["error"] for f in res.failures)
    assert sum("FAILED after 3 attempts" in x for x in lines) == n_bad
    assert json.loads((out / "failures.json").read_text()) == res.failures
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == len(expand_cells(cfg))  # failed cells are in the table, not dropped
    assert {r["status"] for r in rows if r["strategy"] == "disjoint"} == {"failed"}
    assert (out / "sweep.png").stat().st_size > 0
    # the next run retries exactly the failed cells
    log = tmp_path / "log"
    again = run_sweep(
        cfg, out, backend="local", figure=False, task=functools.partial(counting_task, str(log))
    )
    assert again.failures == [] and len(computed(log)) == n_bad
    assert json.loads((out / "failures.json").read_text()) == []


def test_sweep__local_workers_give_the_same_table(tmp_path):
    cfg = parse_config({**SMALL, "models": ["latent"]})
    run_sweep(cfg, tmp_path / "one", backend="local", workers=1, figure=False)
    two = run_sweep(cfg, tmp_path / "two", backend="local", workers=2, figure=False)
    assert len({r["worker"] for r in two.records.values()}) >= 1
    assert (tmp_path / "one/sweep.csv").read_text() == (tmp_path / "two/sweep.csv").read_text()


def test_sweep__run_sweep_argument_errors(tmp_path, monkeypatch):
    cfg = small()
    with pytest.raises(ValueError, match="backend='spark'"):
        run_sweep(cfg, tmp_path, backend="spark")
    with pytest.raises(ValueError, match="workers=0"):
        run_sweep(cfg, tmp_path, backend="local", workers=0)
    with pytest.raises(ValueError, match="address='auto'"):
        run_sweep(cfg, tmp_path, backend="local", address="auto")
    monkeypatch.setitem(sys.modules, "ray", None)  # as in .venv, where Ray is not installed
    with pytest.raises(ValueError, match="Ray is not installed.*--local"):
        run_sweep(cfg, tmp_path / "r", backend="ray")


# ----------------------------------------------------------------------------- CLI
def test_sweep__cli_local(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({**SMALL, "models": ["latent"]}))
    out = tmp_path / "out"
    code = main(["sweep", "--config", str(path), "--local", "--out", str(out), "--no-figure"])
    assert code == 0
    captured = capsys.readouterr()
    n = len(expand_cells(load_config(path)))
    assert f"{n} cells computed, 0 reused, 0 failed" in captured.out
    assert captured.err.count("\n[") + captured.err.startswith("[") == n  # one line per cell
    assert len(read_csv(out / "sweep.csv")) == n
    assert main(["sweep", "--config", str(path), "--local", "--out", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert f"0 cells computed, {n} reused" in captured.out and captured.err == ""
    assert (out / "sweep.png").exists()


def test_sweep__cli_errors(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"scenarios": ["tiny"], "strategies": ["warp"]}))
    assert main(["sweep", "--config", str(path), "--local"]) == 2
    assert "warp" in capsys.readouterr().err
    assert main(["sweep", "--config", str(path), "--local", "--address", "auto"]) == 2
    assert "not allowed with" in capsys.readouterr().err
    good = tmp_path / "g.json"
    good.write_text(json.dumps({"scenarios": ["tiny"], "n_uavs": 1, "strategies": ["same"]}))
    assert main(["sweep", "--config", str(good), "--local", "--retries", "-1"]) == 2
    assert "--retries -1" in capsys.readouterr().err
    assert main(["sweep", "--config", str(good), "--address", "auto", "--workers", "2"]) == 2
    assert "--workers" in capsys.readouterr().err


def test_sweep__cli_failure_exit_code(tmp_path, capsys, monkeypatch):
    path = tmp_path / "s.json"
    path.write_text(
        json.dumps(
            {
                "scenarios": ["tiny"],
                "n_uavs": 1,
                "strategies": ["same"],
                "episodes": 10,
                "retries": 0,
            }
        )
    )

    def broken(cell):
        raise RuntimeError("no luck")

    monkeypatch.setattr(sweep.runners, "run_cell", broken)  # the default task of run_sweep
    code = main(
        ["sweep", "--config", str(path), "--local", "--out", str(tmp_path / "o"), "--quiet"]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "FAILED" in err and "no luck" in err and "run the same command again" in err
