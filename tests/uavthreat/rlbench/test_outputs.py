"""results.json and leaderboard.md from hand-made run records (uavthreat.rlbench.outputs):
the intervals over seeds for 1, 2 and more seeds, and the table of probability of improvement."""

from __future__ import annotations

import json

import pytest

from uavthreat.rlbench import get_suite
from uavthreat.rlbench.outputs import leaderboard_markdown, results_document, statistics_document

SMOKE = get_suite("smoke")
TINY, SMALL = (t.name for t in SMOKE.tasks)
REF = {TINY: 0.5, SMALL: 0.5}


def _rec(seed: int, p: float) -> dict:
    return {
        "seed": seed,
        "p_success": p,
        "p_all": p,
        "mean_steps": 10.0,
        "exposure": 0.1,
        "episodes": 20,
        "budget": 0,
        "train_seconds": 0.0,
        "eval_seconds": 0.0,
        "learning_curve": [],
    }


def _board(runs: dict) -> tuple[dict, str]:
    results = results_document(SMOKE, REF, runs)
    stats = statistics_document(SMOKE, REF, runs)
    json.dumps(results, allow_nan=False)  # as write_json writes it
    return results, leaderboard_markdown(SMOKE, results, stats, [])


def test_outputs__one_seed_has_no_interval_over_seeds():
    runs = {"a": {TINY: [_rec(0, 0.4)], SMALL: [_rec(0, 0.5)]}}
    results, board = _board(runs)
    n = results["agents"]["a"]["tasks"][TINY]["normalised"]
    assert n == {"mean": pytest.approx(0.8), "ci": None, "mean_ci_t": None}
    assert "## Normalised success per task: the Student-t interval" in board
    assert "| a | 0.80 — | 1.00 — |" in board  # both tables


def test_outputs__two_and_three_seeds_give_both_intervals():
    runs = {
        "a": {
            TINY: [_rec(0, 0.0), _rec(1, 0.5)],
            SMALL: [_rec(s, p) for s, p in enumerate((0.1, 0.2, 0.3))],
        }
    }
    results, board = _board(runs)
    tiny = results["agents"]["a"]["tasks"][TINY]["normalised"]  # normalised 0 and 1
    assert tiny["mean"] == pytest.approx(0.5)
    assert tiny["ci"] == [0.0, 1.0]
    assert tiny["mean_ci_t"] == pytest.approx([0.5 - 6.3531, 0.5 + 6.3531], abs=1e-4)
    small = results["agents"]["a"]["tasks"][SMALL]["normalised"]  # 0.2, 0.4, 0.6
    assert small["mean_ci_t"] == pytest.approx([0.4 - 0.49683, 0.4 + 0.49683], abs=1e-4)
    assert "| a | 0.50 [0.00, 1.00] | 0.40 [" in board
    assert "| a | 0.50 [-5.85, 6.85] | 0.40 [-0.10, 0.90] |" in board


def test_outputs__probability_of_improvement_table_in_the_leaderboard():
    runs = {
        "good": {t: [_rec(0, 0.5), _rec(1, 0.45)] for t in REF},
        "bad": {t: [_rec(0, 0.1), _rec(1, 0.0)] for t in REF},
    }
    _, board = _board(runs)
    assert "## Probability of improvement P(row > column)" in board
    rows = {line.split(" | ")[0].strip("| "): line for line in board.splitlines() if "|" in line}
    assert rows["good"].startswith("| good | - | 1.00 [1.00, 1.00] |")
    assert "| bad | 0.00 [0.00, 0.00] | - |" in board
