"""results.json and leaderboard.md from hand-made run records (uavthreat.rlbench.outputs):
the intervals over seeds for 1, 2 and more seeds, and the table of probability of improvement."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavthreat.rlbench import get_suite
from uavthreat.rlbench.efficiency import efficiency_markdown
from uavthreat.rlbench.outputs import (
    headroom_markdown_lines,
    leaderboard_markdown,
    results_document,
    statistics_document,
)
from uavthreat.rlbench.scores import iqm, t_mean_interval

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


def test_outputs__sample_efficiency_is_the_iqm_over_tasks_and_seeds_per_tier():
    """Per tier, the i-th evaluations of every task and seed pooled and normalised by the
    reference's validation score: the IQM of rliable with a band around it, at the mean
    agent-steps; the leaderboard prints it, and a tier without curves is left out."""
    v2 = get_suite("v2")
    easy = [t.name for t in v2.tier_tasks("easy")]
    p = {easy[0]: [0.2, 0.4, 0.6], easy[1]: [0.3, 0.5, 0.9], easy[2]: [0.1, 0.1, 0.8]}
    runs = {
        "ppo": {
            t: [
                {
                    **_rec(s, 0.5),
                    "learning_curve": [
                        [1000 + s, p[t][s] / 2, 0.5],
                        [2000 + s, p[t][s], 0.5],
                        [3000, float("nan"), 0.5],
                    ],
                }
                for s in range(3)
            ]
            for t in easy
        },
        "greedy": {t: [_rec(s, 0.5) for s in range(3)] for t in easy},
    }
    stats = statistics_document(v2, dict.fromkeys(easy, 0.5), runs)
    doc = stats["sample_efficiency"]
    assert set(doc) == {"ppo"} and set(doc["ppo"]) == {"easy"}
    c = doc["ppo"]["easy"]
    assert c["tasks"] == sorted(easy) and c["steps"] == [1001.0, 2001.0]  # NaN point left out
    pooled = np.array([v / 0.5 for t in easy for v in p[t]])
    assert c["iqm"][1] == pytest.approx(float(iqm(pooled)))
    assert c["iqm"][0] == pytest.approx(float(iqm(pooled / 2)))
    assert all(lo <= v <= hi for v, lo, hi in zip(c["iqm"], c["lo"], c["hi"], strict=True))
    row = next(x for x in efficiency_markdown(doc) if x.startswith("| ppo | easy |"))
    assert f"2,001: {c['iqm'][1]:.2f} [{c['lo'][1]:.2f}, {c['hi'][1]:.2f}]" in row


def test_outputs__headroom_table_names_the_best_learned_agent_against_the_ceiling():
    """Per task with headroom: the best *learned* agent (a baseline scoring higher is not it),
    its mean with the t interval over seeds, worst seed, sampled mean and the share of the
    headroom it closed; match-only tasks are left out."""
    v2 = get_suite("v2")

    def runs(ps, budget):
        return [{"p_success": p, "budget": budget} for p in ps]

    results = {
        "tasks": {
            "random15-3uav-k2": {
                "reference": {"mean": 0.5},
                "ceiling": {"mean": 0.9},
                "match_only": False,
            },
            "tiny": {"reference": {"mean": 1.0}, "ceiling": {"mean": 1.0}, "match_only": True},
        },
        "agents": {
            "greedy": {"tasks": {"random15-3uav-k2": {"p_success": 0.95, "runs": runs([0.95], 0)}}},
            "reference-optimize": {
                "tasks": {"random15-3uav-k2": {"p_success": 0.65, "runs": runs([0.65], 0)}}
            },
            "ppo": {
                "tasks": {"random15-3uav-k2": {"p_success": 0.65, "runs": runs([0.6, 0.7], 9)}}
            },
            "dagger-vin": {
                "tasks": {
                    "random15-3uav-k2": {
                        "p_success": 0.775,
                        "runs": runs([0.8, 0.75], 9),
                        "intervals": {"sampled": {"p_success": 0.7}},
                    },
                    "tiny": {"p_success": 1.0, "runs": runs([1.0, 1.0], 9)},
                }
            },
        },
    }
    lines = headroom_markdown_lines(v2, results)
    rows = [x for x in lines if x.startswith("| random15") or x.startswith("| tiny")]
    _, (lo, hi) = t_mean_interval([0.8, 0.75])
    assert rows == [
        f"| random15-3uav-k2 | 0.500 | 0.650 | 0.900 | dagger-vin | 0.775 [{lo:.3f}, {hi:.3f}] "
        "| 0.750 | 0.700 | +0.69 |"
    ]
    assert headroom_markdown_lines(v2, {**results, "tasks": {}}) == []
