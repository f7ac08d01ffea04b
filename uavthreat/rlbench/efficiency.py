"""Sample-efficiency curves: IQM of normalised validation success against agent-steps.

The learning curve of a run (its ``learning_curve``: ``[agent-steps, P(>= k) on the validation
maps, the reference's P(>= k) there]`` at each evaluation, four per run in v2) is normalised
by the reference's validation score. Per agent and tier (the tasks of one tier share a
budget, so the i-th evaluations of their runs stand at about the same agent-steps; a suite
without tiers has one, ``"all"``), the i-th evaluations of every task and seed are pooled
into the IQM with a 95 % stratified-bootstrap band (:func:`~uavthreat.rlbench.scores.
stratified_bootstrap`, the tasks the strata), as rliable draws sample-efficiency curves. An
evaluation index enters only where every task of the tier has it in some run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavthreat.rlbench.scores import iqm, stratified_bootstrap
from uavthreat.rlbench.suites import Suite

__all__ = ["sample_efficiency", "efficiency_markdown"]


def _points(recs: list[dict[str, Any]]) -> dict[int, list[tuple[float, float]]]:
    """Evaluation index -> [(agent-steps, normalised validation success)] over the seeds."""
    out: dict[int, list[tuple[float, float]]] = {}
    for rec in recs:
        for i, (steps, p, ref) in enumerate(rec.get("learning_curve") or []):
            if ref is not None and ref == ref and ref > 0 and p is not None and p == p:
                out.setdefault(i, []).append((float(steps), float(p) / float(ref)))
    return out


def sample_efficiency(suite: Suite, runs: dict[str, dict[str, list]]) -> dict[str, Any]:
    """``{agent: {tier: {"steps", "iqm", "lo", "hi", "tasks"}}}`` (module doc); agents and
    tiers without learning curves are left out."""
    tiers: dict[str, list[str]] = {}
    for t in suite.tasks:
        tiers.setdefault(t.tier or "all", []).append(t.name)
    doc: dict[str, Any] = {}
    for agent, per_task in runs.items():
        for tier, names in tiers.items():
            pts = {t: _points(per_task[t]) for t in names if t in per_task}
            pts = {t: p for t, p in pts.items() if p}
            if not pts:
                continue
            common = sorted(set.intersection(*(set(p) for p in pts.values())))
            curve: dict[str, list] = {"steps": [], "iqm": [], "lo": [], "hi": []}
            for i in common:
                scores = [[v for _, v in pts[t][i]] for t in pts]
                value, (lo, hi) = stratified_bootstrap(scores, iqm)
                curve["steps"].append(float(np.mean([s for t in pts for s, _ in pts[t][i]])))
                curve["iqm"].append(value)
                curve["lo"].append(lo)
                curve["hi"].append(hi)
            if curve["steps"]:
                doc.setdefault(agent, {})[tier] = {**curve, "tasks": sorted(pts)}
    return doc


def efficiency_markdown(doc: dict[str, Any]) -> list[str]:
    """The leaderboard's table: per agent and tier, the IQM [95 % band] at each evaluation."""
    if not doc:
        return []
    lines = [
        "## Sample efficiency: IQM of normalised validation success against agent-steps",
        "",
        "Per tier (one budget), the i-th evaluation of every task and seed pooled: IQM with its "
        "95 % stratified-bootstrap band, on the validation maps (`sample_efficiency.png`).",
        "",
        "| agent | tier | tasks | IQM [95 % band] at agent-steps |",
        "|---|---|---|---|",
    ]
    for agent, per_tier in doc.items():
        for tier, c in per_tier.items():
            cells = "; ".join(
                f"{s:,.0f}: {v:.2f} [{lo:.2f}, {hi:.2f}]"
                for s, v, lo, hi in zip(c["steps"], c["iqm"], c["lo"], c["hi"], strict=True)
            )
            lines.append(f"| {agent} | {tier} | {len(c['tasks'])} | {cells} |")
    return lines
