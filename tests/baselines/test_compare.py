"""Tests of baselines.compare: the strategy comparison, its outputs and the CLI command."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from baselines.cli import main
from baselines.compare import compare_strategies, result_rows
from planners.strategies import STRATEGIES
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
        (["--episodes", "-5"], "--episodes -5"),
        (["--mc-seed", "-1"], "--mc-seed -1"),
    ],
)
def test_compare_cli__bad_options_exit_2(tmp_path, capsys, argv, message):
    code = main(["compare", *SMALL, "--out", str(tmp_path / "x"), *argv])
    assert code == 2
    assert message in capsys.readouterr().err
