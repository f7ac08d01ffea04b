"""Tests of uavthreat.experiments.comparison (the strategy comparison, its outputs, the CLI command) and of
uavthreat.experiments.strategy_eval, the evaluation it shares with the sweep."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from planners.team.strategies import STRATEGIES
from uavthreat.cli.parser import main
from uavthreat.experiments.comparison import compare_strategies, result_rows
from uavthreat.experiments.strategy_eval import DYNAMIC_MAP_NOTE, exact_applies
from uavthreat.experiments.sweeps import expand_cells, parse_config, run_cell
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.evaluation import exact_report
from uavthreat_env.scenario import MapEvent, Scenario
from uavthreat_env.scenarios import barrier

SMALL = ["--scenario", "barrier", "--set", "rows=10", "--set", "cols=10", "--set", "band_rows=2"]


def test_compare_strategies__exact_and_monte_carlo_agree():
    sc = barrier(rows=10, cols=10, band_rows=2, seed=0)
    results = compare_strategies(sc, 3, 1, 4000, seed=1, c=0.1)
    assert [r.strategy for r in results] == list(STRATEGIES)
    for r in results:
        assert r.paths is not None and len(r.paths) == 3
        sigma = np.sqrt(np.maximum(r.exact.distribution * (1 - r.exact.distribution), 1e-12) / 4000)
        assert np.all(
            np.abs(r.monte_carlo.distribution - r.exact.distribution) <= 4 * sigma + 1e-12
        )
    by = {r.strategy: r for r in results}
    # §7 on a barrier under latent: spreading out lowers P(none) and P(all)
    assert by["disjoint"].exact.p_none < by["same"].exact.p_none
    assert by["disjoint"].exact.p_all < by["same"].exact.p_all
    assert by["optimize"].exact.p_at_least(1) >= max(r.exact.p_at_least(1) for r in results) - 1e-12


def test_compare_strategies__keeps_a_strategy_without_paths():
    sc = barrier(rows=10, cols=10, band_rows=2, seed=0)
    results = compare_strategies(sc, 4, 1, 0, strategies=["same", "disjoint"])  # corner: 3 exits
    assert results[1].paths is None and "node-disjoint" in results[1].error
    rows = result_rows(results, 1)
    assert rows[1]["note"].startswith("no paths")
    assert results[0].monte_carlo is None  # episodes = 0: exact only


def test_compare_strategies__bad_arguments_raise():
    sc = barrier(rows=10, cols=10, band_rows=2)
    with pytest.raises(ValueError, match="strategy 'best' is unknown"):
        compare_strategies(sc, 2, strategies=["best"])
    with pytest.raises(ValueError, match="episodes=-1"):
        compare_strategies(sc, 2, episodes=-1)
    with pytest.raises(ValueError, match="not a Scenario"):
        compare_strategies("barrier", 2)


def test_compare_cli__writes_table_csv_json_and_figure(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            *SMALL,
            "--n-uavs",
            "3",
            "--k",
            "2",
            "--episodes",
            "2000",
            "--model",
            "independent",
            "--seed",
            "3",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "| strategy" in printed and "P(>=2) exact" in printed and "model independent" in printed
    assert sorted(p.name for p in out.iterdir()) == [
        "compare.csv",
        "compare.json",
        "compare.png",
    ]  # no temp files
    data = json.loads((out / "compare.json").read_text())
    assert data["model"] == "independent" and data["k"] == 2 and data["mc_seed"] == 3
    assert [s["strategy"] for s in data["strategies"]] == list(STRATEGIES)
    same = data["strategies"][0]
    assert same["monte_carlo"]["episodes"] == 2000 and len(same["exact"]["distribution"]) == 4
    with open(out / "compare.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["strategy"] for r in rows] == list(STRATEGIES)
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--n-uavs", "2", "--k", "3"], "--k 3 exceeds --n-uavs 2"),
        (["--episodes", "-5"], "--episodes: '-5' is not >= 0"),
        (["--mc-seed", "-1"], "--mc-seed -1"),
    ],
)
def test_compare_cli__bad_options_exit_2(tmp_path, capsys, argv, message):
    code = main(["compare", *SMALL, "--out", str(tmp_path / "x"), *argv])
    assert code == 2
    assert message in capsys.readouterr().err


# ----------------------------------------------------------------------- dynamic maps
def _corridor_with_event(n_uavs: int = 2) -> Scenario:
    """A 3x6 map of low risk whose middle column turns dangerous at step 2 (a scripted event)."""
    g = SquareGrid(3, 6)
    prior = RiskMap.from_kill_probability(g, np.full(18, 0.05))
    new = prior.with_p_kill([g.index(r, 3) for r in range(3)], 0.6)
    return Scenario(g, prior, (1, 0), (1, 5), n_uavs=n_uavs, events=(MapEvent(new, step=2),))


def test_compare_strategies__dynamic_map_omits_the_exact_figure():
    # exact_report assumes one static map: on a changing map only Monte Carlo is reported,
    # with the reason, as in the sweep
    sc = _corridor_with_event()
    assert not exact_applies(sc)
    results = compare_strategies(sc, 2, 1, 500, seed=0, strategies=["same", "disjoint"])
    for r in results:
        assert r.paths is not None and r.exact is None and r.note == DYNAMIC_MAP_NOTE
        assert r.monte_carlo is not None and r.monte_carlo.episodes == 500
    # the Monte Carlo figure sees the event: it is not the static prior's exact value
    static = exact_report(sc.risk, results[0].paths)
    assert results[0].monte_carlo.p_all < static.p_all - 0.1
    rows = result_rows(results, 1)
    assert all(not any("exact" in key for key in row) for row in rows)
    assert all(row["note"] == DYNAMIC_MAP_NOTE and "P(>=1) MC" in row for row in rows)
    # on the same map without the event the exact figure is back, without a note
    still = replace(sc, events=())
    (r,) = compare_strategies(still, 2, 1, 0, strategies=["same"])
    assert r.exact is not None and r.note == "" and "note" not in result_rows([r], 1)[0]


def test_compare_and_sweep__one_evaluation_of_a_cell(tmp_path):
    # compare and sweep call the same evaluate_strategy: same paths, same exact and Monte
    # Carlo figures for the same map, strategy, team, c and seed
    sc = barrier(rows=8, cols=8, band_rows=2, seed=0)
    cfg = parse_config(
        {
            "scenarios": [
                {"name": "barrier", "seeds": [0], "params": {"rows": 8, "cols": 8, "band_rows": 2}}
            ],
            "strategies": ["sequential-penalty"],
            "n_uavs": 2,
            "k": 1,
            "episodes": 400,
        }
    )
    (cell,) = expand_cells(cfg)
    record = run_cell(cell)
    (r,) = compare_strategies(
        sc, 2, 1, 400, seed=cell.mc_seed, c=cell.c, strategies=["sequential-penalty"]
    )
    assert record["paths"] == [p.cells.tolist() for p in r.paths]
    assert record["exact"] == r.exact.to_dict()
    assert record["monte_carlo"] == r.monte_carlo.to_dict()


def test_compare_cli__dynamic_scenario_writes_monte_carlo_only(tmp_path, capsys):
    out = tmp_path / "dyn"
    argv = ["compare", "--scenario", "paper-dynamic", "--n-uavs", "2", "--episodes", "300"]
    code = main([*argv, "--strategies", "same", "disjoint", "--out", str(out), "--no-progress"])
    assert code == 0
    printed = capsys.readouterr().out
    header = printed.split("\n\n")[1].splitlines()[0]
    assert "exact" not in header and "P(>=1) MC" in header and "note" in header
    data = json.loads((out / "compare.json").read_text())
    assert all(s["exact"] is None and s["note"] == DYNAMIC_MAP_NOTE for s in data["strategies"])
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_and_plan__bad_scenario_and_strategies_are_named():
    from uavthreat.experiments.planning import plan_scenario

    sc = barrier()
    with pytest.raises(ValueError, match=r"strategies='same' is not a list.*\['same'\]"):
        compare_strategies(sc, 2, strategies="same")  # had read the letters 's', 'a', ...
    with pytest.raises(ValueError, match="scenario=None is not a Scenario"):
        plan_scenario(None)
