"""The two intervals of a task's score: over seeds, and from the noise of the test episodes.

The interval over seeds (:func:`~uavthreat.rlbench.scores.bootstrap_mean_interval` of the runs'
P(>= k)) says how much another training seed moves the score; the episode interval says how
much another draw of the same number of test episodes would move one run's P(>= k), the 95 %
half-width ``1.96 sqrt(p (1 - p) / n)`` at the runs' mean p with ``n`` test episodes per run
(:func:`~uavthreat.rlbench.suites.episode_half_width`; at most 0.0099 on v2's 9,800). When the
episode half-width is small beside the seed interval, the test set is large enough: the spread
is the agent's, not the evaluation's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavthreat.rlbench.scores import seed_interval
from uavthreat.rlbench.suites import Suite, episode_half_width

__all__ = ["task_intervals", "intervals_markdown"]


def task_intervals(recs: list[dict[str, Any]], ref_p: float) -> dict[str, Any]:
    """``{"p_success": mean, "seeds_ci": [lo, hi], "episode_half_width": hw,
    "normalised_episode_half_width": hw / ref, "episodes": n per run, "worst_seed": min P(>= k),
    "sampled": the same three of its sampled actions (learned agents)}`` of one agent's runs
    on one task (runs that flew no episode, an unsupported recipe, give hw None; a single run
    gives ``seeds_ci`` None)."""
    p = [float(r["p_success"]) for r in recs]
    m = float(np.mean(p))
    sampled = [float(r["sampled"]["p_success"]) for r in recs if r.get("sampled")]
    flown = [int(r["episodes"]) for r in recs if r.get("episodes")]
    n = int(min(flown)) if flown else 0
    hw = episode_half_width(n, float(np.clip(np.mean(p), 0.0, 1.0))) if n else None
    return {
        "p_success": m,
        "seeds_ci": seed_interval(p),  # None for one seed
        "episode_half_width": hw,
        "normalised_episode_half_width": (hw / ref_p if hw is not None and ref_p > 0 else None),
        "episodes": n,
        "worst_seed": float(min(p)),
        # a learned agent's sampled actions (every run): mean, interval over seeds, worst seed
        **(
            {
                "sampled": {
                    "p_success": float(np.mean(sampled)),
                    "seeds_ci": seed_interval(sampled),
                    "worst_seed": float(min(sampled)),
                }
            }
            if sampled and len(sampled) == len(recs)
            else {}
        ),
    }


def _ci(ci: list[float] | None) -> str:
    return "—" if ci is None else f"[{ci[0]:.3f}, {ci[1]:.3f}]"


def intervals_markdown(suite: Suite, results: dict[str, Any]) -> list[str]:
    """The leaderboard's table of P(>= k) with both intervals, task by task."""
    lines = [
        "## P(>= k): the interval over seeds beside the episode interval",
        "",
        "95 % bootstrap interval of the mean over seeds; 95 % half-width of one run's P(>= k) "
        "from the noise of its test episodes, 1.96 sqrt(p (1 - p) / n). Deterministic actions "
        "(the score) and, for a learned agent, its sampled actions, each with its worst seed.",
        "",
        "| task | tier | agent | P(>=k) | interval over seeds | episode half-width | "
        "episodes per run | worst seed | sampled P(>=k) | sampled: interval over seeds | "
        "sampled: worst seed |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in suite.tasks:
        for a, d in results["agents"].items():
            iv = d["tasks"].get(t.name, {}).get("intervals")
            if iv is None:
                continue
            hw, ci, sm = iv["episode_half_width"], iv["seeds_ci"], iv.get("sampled")
            lines.append(
                f"| {t.name} | {t.tier or '-'} | {a} | {iv['p_success']:.3f} | {_ci(ci)} | "
                f"{'n/a' if hw is None else f'± {hw:.4f}'} | {iv['episodes']} | "
                f"{iv['worst_seed']:.3f} | "
                + (
                    "- | - | - |"
                    if sm is None
                    else f"{sm['p_success']:.3f} | {_ci(sm['seeds_ci'])} | {sm['worst_seed']:.3f} |"
                )
            )
    return lines
