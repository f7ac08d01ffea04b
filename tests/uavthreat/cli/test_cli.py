"""Tests of the ``uavthreat`` CLI (plan, demo, errors) and of baselines.figures."""

from __future__ import annotations

import csv
import json
import os

import matplotlib.image
import numpy as np
import pytest

import planners
from planners.refine import max_r_min, refine_path
from uavthreat.cli import parser as cli
from uavthreat.cli.args import parse_set
from uavthreat.experiments.figures import plot_plan
from uavthreat.experiments.paper_demo.run import (
    DEMO_STEPS,
    FIG65_TIE_BREAK_C,
    DemoSection,
    run_demo,
)
from uavthreat.experiments.tables import markdown_table
from uavthreat_env.scenarios import make_scenario, paper_section8, save_scenario, tiny

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def assert_png(path, min_side=200):
    assert path.read_bytes()[:8] == PNG_MAGIC
    img = matplotlib.image.imread(path)
    assert img.ndim == 3 and min(img.shape[:2]) >= min_side and img.shape[2] in (3, 4)
    # Not a blank canvas: the map and paths put many distinct colours on it.
    assert len(np.unique(img.reshape(-1, img.shape[2])[::37], axis=0)) > 20


def run_cli(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


# ------------------------------------------------------------------------------ plan
@pytest.mark.parametrize(("c", "method"), [(0.0, "bellman-ford"), (0.1, "dijkstra")])
def test_cli__plan_one_uav_matches_plan_path(tmp_path, capsys, c, method):
    out = tmp_path / "out"
    code, stdout, _ = run_cli(
        ["plan", "--scenario", "paper", "--c", c, "--method", method, "--out", out], capsys
    )
    assert code == 0
    assert_png(out / "plan.png")
    data = json.loads((out / "plan.json").read_text())
    s = paper_section8()
    ref = planners.plan_path(s.risk, s.origin, s.target, c=c, method=method)
    (uav,) = data["uavs"]
    assert uav["cell_ids"] == ref.cells.tolist()
    assert uav["cells"] == [list(s.grid.row_col(int(x))) for x in ref.cells]
    assert uav["cost"] == pytest.approx(ref.cost, abs=1e-12)
    assert uav["survival"] == pytest.approx(ref.survival, abs=1e-12)
    assert uav["length"] == pytest.approx(ref.length, abs=1e-12)
    curve = refine_path(s.grid, ref, max_r_min(s.grid))
    assert uav["refined_length"] == pytest.approx(curve.length) and uav["feasible"] is True
    assert (
        data["c"] == c
        and data["method"] == method
        and data["r_min"] == pytest.approx(max_r_min(s.grid))
    )
    assert data["origin"] == [29, 29] and data["target"] == [2, 4] and data["grid"] == s.grid.spec()
    assert f"{ref.cost:.4f}" in stdout
    assert sorted(os.listdir(out)) == ["plan.json", "plan.png"]  # no temporary files left


def test_cli__plan_team_matches_plan_team(tmp_path, capsys):
    out = tmp_path / "team"
    argv = [
        "plan",
        "--scenario",
        "paper",
        "--seed",
        2,
        "--n-uavs",
        3,
        "--penalty",
        0.5,
        "--c",
        0.1,
        "--out",
        out,
    ]
    code, _, _ = run_cli(argv, capsys)
    assert code == 0
    data = json.loads((out / "plan.json").read_text())
    s = paper_section8(seed=2)
    team = planners.plan_team(s.risk, s.origin, s.target, 3, 0.5, c=0.1)
    assert data["n_uavs"] == 3 and data["penalty"] == 0.5
    assert [u["cell_ids"] for u in data["uavs"]] == [p.cells.tolist() for p in team]
    assert [u["cost"] for u in data["uavs"]] == pytest.approx([p.cost for p in team])
    assert [u["survival"] for u in data["uavs"]] == pytest.approx([p.survival for p in team])
    assert [u["uav"] for u in data["uavs"]] == [1, 2, 3]
    assert_png(out / "plan.png")


def test_cli__plan_flags_large_r_min(tmp_path, capsys):
    out = tmp_path / "r"
    code, stdout, _ = run_cli(["plan", "--scenario", "tiny", "--r-min", 2.0, "--out", out], capsys)
    assert code == 0
    (uav,) = json.loads((out / "plan.json").read_text())["uavs"]
    assert uav["feasible"] is False and uav["violations"]
    assert all(v["max_r_min"] < 2.0 for v in uav["violations"])
    assert "cannot smooth" in stdout


def test_cli__plan_scenario_file_and_parameters(tmp_path, capsys):
    path = tmp_path / "hex.npz"
    hexmap = make_scenario("random-areas", rows=9, cols=12, grid="hex", seed=4)
    save_scenario(hexmap, path)
    code, _, _ = run_cli(["plan", "--scenario", path, "--c", 0.05, "--out", tmp_path / "a"], capsys)
    assert code == 0
    via_file = json.loads((tmp_path / "a" / "plan.json").read_text())
    argv = [
        "plan",
        "--scenario",
        "random-areas",
        "--set",
        "rows=9",
        "--set",
        "cols=12",
        "--set",
        "grid=hex",
    ]
    code, _, _ = run_cli(
        [*argv, "--seed", 4, "--c", 0.05, "--save-scenario", "--out", tmp_path / "b"], capsys
    )
    assert code == 0
    via_set = json.loads((tmp_path / "b" / "plan.json").read_text())
    assert via_file["uavs"] == via_set["uavs"] and via_file["grid"]["kind"] == "hex"
    ref = planners.plan_path(hexmap.risk, hexmap.origin, hexmap.target, c=0.05)
    assert via_file["uavs"][0]["cell_ids"] == ref.cells.tolist()
    assert (tmp_path / "b" / "scenario.npz").is_file()
    assert_png(tmp_path / "a" / "plan.png", min_side=150)


# ------------------------------------------------------------------------------ demo
def test_cli__demo_writes_figures_and_summary(tmp_path, capsys):
    out = tmp_path / "runs" / "demo"
    code, stdout, _ = run_cli(["demo", "--out", out], capsys)
    assert code == 0
    for name in ("fig6_5.png", "fig6_6.png", "fig6_9.png"):
        assert_png(out / name)
    rows = [
        r
        for r in csv.DictReader((out / "summary.csv").open())
        if r["section"].startswith("§8 static")
    ]
    assert [r["UAV"] for r in rows] == ["1", "1", "1", "2", "3"]
    s = paper_section8()
    for row, c in zip(rows[:2], (FIG65_TIE_BREAK_C, 0.1), strict=True):
        ref = planners.plan_path(s.risk, s.origin, s.target, c=c)
        assert int(row["cells"]) == len(ref.cells)
        assert float(row["cost"]) == pytest.approx(ref.cost)
        assert float(row["survival"]) == pytest.approx(ref.survival)
        assert float(row["length"]) == pytest.approx(ref.length)
    # Figures 6.5 / 6.6: the safe path is longer and risk-free, the c = 0.1 one shorter but risky.
    assert float(rows[0]["survival"]) == 1.0 and float(rows[1]["survival"]) < 1.0
    safest = planners.plan_path(
        s.risk, s.origin, s.target, c=0.0
    )  # the tie-break keeps Eq. 6's optimum
    assert safest.survival == 1.0
    assert float(rows[1]["length"]) < float(rows[0]["length"])
    team = planners.plan_team(s.risk, s.origin, s.target, 3, 1.0, c=0.1)
    assert [float(r["cost"]) for r in rows[2:]] == pytest.approx([p.cost for p in team])
    md = (out / "summary.md").read_text()
    assert "Fig 6.5" in md and "![fig6_9.png](fig6_9.png)" in md and "| case" in md
    assert "Fig 6.9" in stdout and "survival" in stdout


def test_cli__demo_steps_are_pluggable(tmp_path):
    def extra(out_dir, seed):
        (out_dir / "extra.txt").write_text(str(seed))
        return [DemoSection("extra", [{"metric": "x", "value": 1.5}], ["extra.txt"], "note")]

    sections = run_demo(tmp_path, seed=3, steps=[extra])
    assert [s.title for s in sections] == ["extra"]
    assert (tmp_path / "extra.txt").read_text() == "3"
    assert "## extra" in (tmp_path / "summary.md").read_text()
    assert list(csv.DictReader((tmp_path / "summary.csv").open())) == [
        {"section": "extra", "metric": "x", "value": "1.5"}
    ]
    assert DEMO_STEPS and callable(DEMO_STEPS[0])


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["plan", "--scenario", "nosuch", "--out", "o"],
            "scenario 'nosuch' is unknown: use one of",
        ),
        (["plan", "--scenario", "missing.npz", "--out", "o"], "no such file"),
        (["plan", "--c", "-1", "--out", "o"], "argument --c: '-1' is negative"),
        (["plan", "--c", "abc", "--out", "o"], "argument --c: 'abc' is not a number"),
        (["plan", "--c", "nan", "--out", "o"], "not a finite number"),
        (["plan", "--n-uavs", "0", "--out", "o"], "argument --n-uavs: '0' is not >= 1"),
        (["plan", "--penalty", "-2", "--n-uavs", "2", "--out", "o"], "argument --penalty"),
        (["plan", "--r-min", "0", "--out", "o"], "argument --r-min: '0' is not > 0"),
        (["plan", "--method", "astar", "--out", "o"], "invalid choice: 'astar'"),
        (
            ["plan", "--scenario", "tiny", "--seed", "3", "--out", "o"],
            r"takes no parameter\(s\) \['seed'\]",
        ),
        (
            ["plan", "--scenario", "random-areas", "--set", "grid=tri", "--out", "o"],
            "grid='tri' is unknown",
        ),
        (["plan", "--scenario", "random-areas", "--set", "rows", "--out", "o"], "is not KEY=VALUE"),
        (["plan", "--scenario", "paper", "--seed", "-1", "--out", "o"], "--seed: '-1' is not >= 0"),
        (["plan"], "the following arguments are required: --out"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        ([], "give a command"),
        (["demo", "--seed", "-4", "--out", "o"], "--seed -4 must be >= 0"),
    ],
)
def test_cli__bad_arguments_exit_2_with_message(tmp_path, monkeypatch, capsys, argv, message):
    import re

    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(argv, capsys)
    assert code == 2
    assert re.search(message, err), err
    assert "uavthreat" in err
    assert not (tmp_path / "o" / "plan.json").exists()


def test_cli__corrupt_scenario_file_and_unreachable_target(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    code, _, err = run_cli(["plan", "--scenario", bad, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "uavthreat: error: scenario file" in err and "corrupt" in err
    walled = make_scenario("random-areas", rows=6, cols=6, k=0, seed=0)
    p = np.zeros((6, 6))
    p[:, 3] = 1.0  # an impassable wall cuts the target off
    from uavthreat_env import RiskMap

    walled = walled.replace(risk=RiskMap.from_kill_probability(walled.grid, p))
    save_scenario(walled, tmp_path / "walled.npz")
    code, _, err = run_cli(
        ["plan", "--scenario", tmp_path / "walled.npz", "--out", tmp_path / "w"], capsys
    )
    assert code == 2 and "uavthreat: error: no path" in err


def test_cli__out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run_cli(["plan", "--scenario", "tiny", "--out", f], capsys)
    assert code == 2 and "is a file" in err


def test_cli__help_and_version(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "plan" in out and "demo" in out
    assert cli.main(["plan", "--help"]) == 0
    assert "--penalty" in capsys.readouterr().out
    assert cli.main(["--version"]) == 0
    assert "uavthreat" in capsys.readouterr().out


def test_cli__one_command_module_each_apart_from_the_library():
    import importlib

    assert [name.rsplit(".", 1)[1] for name in cli.COMMANDS] == [
        "plan",
        "demo",
        "compare",
        "sweep",
        "train",
        "evaluate",
        "benchmark_rl",
        "serve",
    ]
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert list(sub.choices) == [
        "plan",
        "demo",
        "compare",
        "sweep",
        "train",
        "evaluate",
        "benchmark-rl",
        "serve",
    ]
    for name in cli.COMMANDS:
        assert name.startswith("uavthreat.cli."), name
        module = importlib.import_module(name)
        assert callable(module.add_arguments) and callable(module.run)
        assert isinstance(module.HELP, str)
        assert module.__all__ == ["add_arguments", "run"]  # a command, not a library
    for library in (
        "uavthreat.experiments.comparison",
        "uavthreat.experiments.paper_demo.run",
        "uavthreat.experiments.sweeps",
        "uavthreat.experiments.planning",
        "uavthreat.experiments.model_eval",
        "uavthreat.rlbench.models",
    ):
        module = importlib.import_module(library)
        assert not hasattr(module, "add_arguments"), library


# ---------------------------------------------------------------------- helpers
def test_cli__parse_set_and_markdown_table():
    assert parse_set("rows=50") == ("rows", 50)
    assert parse_set("grid=hex") == ("grid", "hex")
    assert parse_set("p-max=0.5") == ("p_max", 0.5)
    assert parse_set("origin=[3, 4]") == ("origin", [3, 4])
    table = markdown_table([{"a": 1, "b": 0.123456}, {"a": 22, "c": "z"}])
    lines = table.splitlines()
    assert lines[0].split("|")[1:4] == [" a  ", " b      ", " c "]
    assert "0.1235" in lines[2] and lines[1].startswith("|---")


# ---------------------------------------------------------------------- figures
def test_figures__plot_plan_square_hex_and_errors(tmp_path):
    s = tiny()
    p = planners.plan_path(s.risk, s.origin, s.target)
    fig = plot_plan(s, p, title="tiny", out=tmp_path / "t.png")
    assert_png(tmp_path / "t.png", min_side=150)
    ax = fig.axes[0]
    assert ax.get_title() == "tiny"
    # The map is the grayscale P(S) image, darker = higher (gray_r), in the grid's extent.
    (img,) = ax.get_images()
    assert img.get_cmap().name == "gray_r" and np.allclose(
        img.get_array(), s.grid.as_image(s.risk.p_kill)
    )
    line = ax.get_lines()[0]
    assert np.allclose(np.c_[line.get_xdata(), line.get_ydata()], s.grid.centers[p.cells])
    assert "*" in [ln.get_marker() for ln in ax.get_lines()]  # the target, as in the paper

    h = make_scenario("random-areas", rows=7, cols=9, grid="hex", seed=1, n_uavs=2)
    team = planners.plan_team(h.risk, h.origin, h.target, 2, 1.0)
    curves = [refine_path(h.grid, q, max_r_min(h.grid)) for q in team]
    fig = plot_plan(h.risk, team, curves, marks=[((3, 3), "^", "report")], out=tmp_path / "h.png")
    ax = fig.axes[0]
    assert not ax.get_images() and len(ax.collections[0].get_paths()) == h.grid.n_cells  # hexagons
    styles = [ln.get_linestyle() for ln in ax.get_lines() if ln.get_label().endswith("(refined)")]
    assert styles == ["-", "--"]  # vehicle 1 solid, vehicle 2 dashed (Figure 6.9)
    assert_png(tmp_path / "h.png", min_side=150)

    with pytest.raises(ValueError, match="refined has 1 entries for 2 paths"):
        plot_plan(h, team, curves[:1])
    with pytest.raises(ValueError, match="not a Scenario or RiskMap"):
        plot_plan("paper", [])
    with pytest.raises(ValueError, match=r"refined\[0\] has shape"):
        plot_plan(s, p, [np.zeros(3)])


def test_cli__plan_says_which_scenario_file_is_its_own(tmp_path, capsys):
    # a re-run into the same --out left the earlier run's scenario.npz beside the new plan,
    # with nothing to tell them apart
    out = tmp_path / "o"
    code, _, _ = run_cli(["plan", "--scenario", "tiny", "--save-scenario", "--out", out], capsys)
    assert code == 0 and json.loads((out / "plan.json").read_text())["scenario_file"] == (
        "scenario.npz"
    )
    code, stdout, _ = run_cli(["plan", "--scenario", "paper", "--out", out], capsys)
    assert code == 0 and json.loads((out / "plan.json").read_text())["scenario_file"] is None
    assert "scenario.npz was not written by this run" in stdout
    assert (out / "scenario.npz").is_file()  # kept: the command deletes nothing
    code, stdout, _ = run_cli(["plan", "--scenario", out / "scenario.npz", "--out", out], capsys)
    assert code == 0 and "not written by this run" not in stdout  # it is this plan's input


def test_cli__plan_json_rebuilds_its_map(tmp_path, capsys):
    """plan.json of two seeds of random-areas had differed only in their paths."""
    plans = []
    for seed in (3, 4):
        out = tmp_path / str(seed)
        argv = ["plan", "--scenario", "random-areas", "--set", "rows=12", "--set", "cols=12"]
        assert run_cli([*argv, "--seed", seed, "--out", out], capsys)[0] == 0
        plans.append(json.loads((out / "plan.json").read_text()))
    for seed, plan in zip((3, 4), plans, strict=True):
        assert plan["scenario_arg"] == "random-areas"
        assert plan["scenario_params"] == {"rows": 12, "cols": 12, "seed": seed}
        again = make_scenario(plan["scenario_arg"], **plan["scenario_params"])
        assert (
            planners.plan_path(again.risk, again.origin, again.target).cells.tolist()
            == (plan["uavs"][0]["cell_ids"])
        )


def test_cli__compare_on_a_map_that_changes_in_flight(tmp_path, capsys):
    # Monte Carlo is the only figure there: monte_carlo flies such maps step by step, and with
    # --episodes 0 the advice leaves out "a smaller --n-uavs", which cannot help
    argv = ["compare", "--scenario", "paper-dynamic", "--n-uavs", 2, "--no-progress"]
    argv += ["--strategies", "same", "disjoint"]
    code, stdout, _ = run_cli([*argv, "--episodes", 0, "--out", tmp_path / "a"], capsys)
    assert code == 0
    assert "give --episodes N > 0 for Monte Carlo." in stdout and "smaller" not in stdout
    code, stdout, _ = run_cli([*argv, "--episodes", 300, "--out", tmp_path / "b"], capsys)
    assert code == 0 and "no figure" not in stdout
    got = json.loads((tmp_path / "b" / "compare.json").read_text())["strategies"]
    assert [r["strategy"] for r in got] == ["same", "disjoint"]
    for r in got:
        assert r["exact"] is None and "changes during the flight" in r["note"]
        mc = r["monte_carlo"]
        assert mc["episodes"] == sum(mc["counts"]) == 300 and len(mc["counts"]) == 3
        assert mc["interval_95"]["1"][0] <= mc["p_at_least"]["1"] <= mc["interval_95"]["1"][1]
