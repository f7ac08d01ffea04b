"""The RL benchmark protocol with its runs as Ray tasks (uavthreat.rlbench, --address)."""

from __future__ import annotations

import json

from uavthreat.rlbench import run_benchmark

AGENTS = ["random", "greedy", "reference"]


def _runs(doc: dict) -> dict:
    return {
        (a, t): [(r["seed"], r["p_success"], r["mean_steps"]) for r in task["runs"]]
        for a, d in doc["agents"].items()
        for t, task in d["tasks"].items()
    }


def test_rlbench_ray__runs_as_ray_tasks_match_the_local_runs(ray_local, tmp_path):
    local = run_benchmark("smoke", AGENTS, 2, tmp_path / "local", figures=False)
    remote = run_benchmark("smoke", AGENTS, 2, tmp_path / "ray", address="auto", figures=False)
    assert remote.ran == local.ran == len(AGENTS) * 2 * 2
    assert _runs(remote) == _runs(local)
    # the references and ceilings, Ray tasks too, are the local ones
    assert remote["tasks"] == local["tasks"] and set(remote["tasks"]) == {"tiny", "random-8x8"}
    doc = json.loads((tmp_path / "ray" / "results.json").read_text())
    assert doc["agents"]["reference"]["aggregate"]["iqm"] == 1.0
    again = run_benchmark("smoke", AGENTS, 2, tmp_path / "ray", address="auto", figures=False)
    assert again.ran == 0 and again.skipped == len(AGENTS) * 2 * 2
