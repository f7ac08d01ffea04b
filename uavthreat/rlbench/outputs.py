"""The outputs of a benchmark directory, written atomically from its run files.

:func:`collect` reads ``OUT/runs/*/*/seed_*.json`` and ``OUT/reference/*.json`` of one suite
version (records that match their sha256 only, failed runs left out);
:func:`results_document` builds ``results.json`` (the schema of ``docs/leaderboard.md``);
:func:`statistics_document` the further statistics (median interval, probability of
improvement, performance profiles, learning curves, sample-efficiency curves:
:mod:`.efficiency`) of ``statistics.json``;
:func:`leaderboard_markdown` the ``leaderboard.md``; :func:`write_outputs` writes them, the runs
in marl-eval's format (``marl_eval.json``, :mod:`.marl_eval`), with the
figures (:mod:`baselines.figures`) and an animation per task (:mod:`.animation`).

The score of a run is its normalised success: its P(>= k) divided by the reference's P(>= k)
on the same test episodes (``OUT/reference/TASK.json``). Every task also reports the
reference's P(>= k), the clairvoyant ceiling and the headroom between them with 95 % intervals
(``OUT/ceiling/TASK.json``, :mod:`uavthreat.rlbench.ceiling`), and whether it is match-only
(headroom below 0.02: learning can at best match the planner there).
"""

from __future__ import annotations

import os
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from uavthreat.rlbench.ceiling import MATCH_ONLY_HEADROOM, ceiling_path, task_ceiling_summary
from uavthreat.rlbench.efficiency import efficiency_markdown, sample_efficiency
from uavthreat.rlbench.intervals import intervals_markdown, task_intervals
from uavthreat.rlbench.marl_eval import MARL_EVAL, marl_eval_document
from uavthreat.rlbench.pinned import configs_markdown, suite_configs
from uavthreat.rlbench.recipes import AGENTS
from uavthreat.rlbench.runs import read_run, reference_path, run_matches
from uavthreat.rlbench.scores import (
    aggregate,
    bootstrap_mean_interval,
    median,
    performance_profile,
    probability_of_improvement,
    seed_interval,
    stratified_bootstrap,
    t_mean_interval,
)
from uavthreat.rlbench.suites import Suite
from uavthreat_env.atomic import write_json, write_text_atomic

__all__ = [
    "collect",
    "collect_ceilings",
    "results_document",
    "statistics_document",
    "leaderboard_markdown",
    "ceiling_markdown_lines",
    "headroom_markdown_lines",
    "write_outputs",
    "RUN_KEYS",
    "PROFILE_TAUS",
]

#: The keys of a run in ``results.json`` (``agents.NAME.tasks.TASK.runs[i]``).
RUN_KEYS = (
    "seed",
    "normalised",
    "p_success",
    "p_all",
    "mean_steps",
    "exposure",
    "episodes",
    "budget",
    "train_seconds",
    "eval_seconds",
)
#: Thresholds tau of the performance profiles (normalised score).
PROFILE_TAUS = np.linspace(0.0, 1.2, 61)


def _agent_order(names: list[str]) -> list[str]:
    known = [a for a in AGENTS if a in names]
    return known + sorted(n for n in names if n not in AGENTS)


def collect(out: str | os.PathLike, suite: Suite) -> tuple[dict[str, float], dict]:
    """``(reference P(>= k) per task, {agent: {task: [run records by seed]}})`` of ``out``."""
    out = FilePath(out)
    ref: dict[str, float] = {}
    for t in suite.tasks:
        rec = read_run(reference_path(out, t.name))
        if run_matches(rec, suite, t):
            ref[t.name] = float(rec["p_success"])
    runs: dict[str, dict[str, list]] = {}
    root = out / "runs"
    for agent_dir in sorted(p for p in root.glob("*") if p.is_dir()):
        for t in suite.tasks:
            if t.name not in ref:
                continue
            recs = []
            for f in sorted((agent_dir / t.name).glob("seed_*.json")):
                rec = read_run(f)
                if run_matches(rec, suite, t) and not rec.get("failed"):  # a crash is no score
                    recs.append(rec)
            if recs:
                recs.sort(key=lambda r: r["seed"])
                runs.setdefault(agent_dir.name, {})[t.name] = recs
    return ref, {a: runs[a] for a in _agent_order(list(runs))}


def collect_ceilings(out: str | os.PathLike, suite: Suite) -> dict[str, dict[str, Any]]:
    """``{task: ceiling record}`` of ``out`` (the records of this suite version only)."""
    found = {}
    for t in suite.tasks:
        rec = read_run(ceiling_path(out, t.name))
        if run_matches(rec, suite, t):
            found[t.name] = rec
    return found


def _normalised(rec: dict[str, Any], ref_p: float) -> float:
    return float(rec["p_success"]) / ref_p if ref_p > 0 else float("nan")


def _scores(ref: dict[str, float], per_task: dict[str, list]) -> list[list[float]]:
    return [[_normalised(r, ref[t]) for r in recs] for t, recs in per_task.items()]


def results_document(
    suite: Suite, ref: dict[str, float], runs: dict, ceilings: dict[str, dict] | None = None
) -> dict[str, Any]:
    """``results.json`` (schema in ``docs/leaderboard.md``); ``tasks`` holds, per task with a
    ceiling record, the reference, ``ceiling``, ``headroom`` and ``match_only``."""
    agents: dict[str, Any] = {}
    tiered = any(t.tier for t in suite.tasks)  # v2 on; the schema of v1 and smoke as it was
    for agent, per_task in runs.items():
        tasks: dict[str, Any] = {}
        for t, recs in per_task.items():
            norm = [_normalised(r, ref[t]) for r in recs]
            m, ci_t = t_mean_interval(norm)
            tasks[t] = {
                # both 95 % intervals of the mean over seeds; None for one seed
                "normalised": {
                    "mean": m,
                    "ci": seed_interval(norm),
                    "mean_ci_t": None if ci_t is None else [ci_t[0], ci_t[1]],
                },
                "p_success": float(np.mean([r["p_success"] for r in recs])),
                "p_all": float(np.mean([r["p_all"] for r in recs])),
                # from v2: the interval over seeds beside the episode one (rlbench.intervals)
                **({"intervals": task_intervals(recs, ref[t])} if tiered else {}),
                "runs": [
                    {
                        **{k: r.get(k) for k in RUN_KEYS if k != "normalised"},
                        "normalised": n,
                        **({"unsupported": r["unsupported"]} if r.get("unsupported") else {}),
                        **({"sampled": r["sampled"]} if r.get("sampled") else {}),
                    }
                    for r, n in zip(recs, norm, strict=True)
                ],
            }
        agg = aggregate(_scores(ref, per_task))
        agents[agent] = {
            "tasks": tasks,
            "aggregate": {
                k: agg[k]
                for k in (
                    "iqm",
                    "iqm_ci",
                    "mean",
                    "mean_ci",
                    "median",
                    "optimality_gap",
                    "optimality_gap_ci",
                )
            },
        }
    tasks = {
        t.name: task_ceiling_summary(ceilings[t.name])
        for t in suite.tasks
        if t.name in (ceilings or {})
    }
    doc = {"suite": suite.name, "version": suite.version, "tasks": tasks, "agents": agents}
    pinned = suite_configs(suite)
    if pinned is not None:  # the pinned agent configs the runs were trained with
        doc["configs"] = {"sha256": pinned.sha256, **pinned.document}
    return doc


def _band(curves: list[list[list[float]]]) -> dict[str, list] | None:
    """Mean normalised validation success over seeds at each evaluation, with a bootstrap band.

    The i-th evaluations of the seeds are taken together (their step counts differ a little
    where imitation overshoots the budget), at their mean step count.
    """
    rows: dict[int, list[tuple[float, float]]] = {}
    for curve in curves:
        for i, (steps, p, ref) in enumerate(curve):
            if ref is not None and ref > 0 and p is not None and p == p:  # NaN: not evaluated
                rows.setdefault(i, []).append((float(steps), p / ref))
    if not rows:
        return None
    steps, mean, lo, hi = [], [], [], []
    for i in sorted(rows):
        m, ci = bootstrap_mean_interval([v for _, v in rows[i]])
        steps.append(float(np.mean([s for s, _ in rows[i]])))
        mean.append(m)
        lo.append(ci[0])
        hi.append(ci[1])
    return {"steps": steps, "mean": mean, "lo": lo, "hi": hi}


def statistics_document(suite: Suite, ref: dict[str, float], runs: dict) -> dict[str, Any]:
    """The statistics beyond ``results.json``: median interval, probability of improvement
    (agents with runs on the same tasks), performance profiles and learning curves."""
    scores = {a: _scores(ref, per_task) for a, per_task in runs.items()}
    tasks_of = {a: list(per_task) for a, per_task in runs.items()}
    doc: dict[str, Any] = {
        "suite": suite.name,
        "version": suite.version,
        "reference_p_success": ref,
        "median_ci": {},
        "probability_of_improvement": {},
        "performance_profiles": {"taus": PROFILE_TAUS.tolist()},
        "learning_curves": {},
    }
    for a, sc in scores.items():
        doc["median_ci"][a] = list(stratified_bootstrap(sc, median)[1])
        prof, lo, hi = performance_profile(sc, PROFILE_TAUS)
        doc["performance_profiles"][a] = {
            "profile": prof.tolist(),
            "lo": lo.tolist(),
            "hi": hi.tolist(),
        }
        for b, sb in scores.items():
            if a != b and tasks_of[a] == tasks_of[b]:
                p, ci = probability_of_improvement(sc, sb)
                doc["probability_of_improvement"].setdefault(a, {})[b] = {
                    "p": p,
                    "ci": [ci[0], ci[1]],
                }
        curves = {}
        for t, recs in runs[a].items():
            band = _band([r.get("learning_curve") or [] for r in recs])
            if band is not None:
                curves[t] = band
        if curves:
            doc["learning_curves"][a] = curves
    doc["sample_efficiency"] = sample_efficiency(suite, runs)
    return doc


def _ci(value: float, ci: list[float]) -> str:
    return f"{value:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


#: A cell of an interval that is undefined (one seed).
_UNDEFINED = "—"


def _mean_ci(mean: float, ci: list[float] | None) -> str:
    return f"{mean:.2f} " + (_UNDEFINED if ci is None else f"[{ci[0]:.2f}, {ci[1]:.2f}]")


def _per_task_lines(agents: dict[str, Any], task_names: list[str], key: str) -> list[str]:
    """The table of normalised success per agent (rows) and task (columns) with the interval
    ``key`` of ``normalised`` (``ci`` the bootstrap, ``mean_ci_t`` the Student-t)."""
    lines = ["| agent | " + " | ".join(task_names) + " |", "|---" * (len(task_names) + 1) + "|"]
    for a, d in agents.items():
        cells = []
        for t in task_names:
            n = d["tasks"].get(t, {}).get("normalised")
            cells.append("-" if n is None else _mean_ci(n["mean"], n.get(key)))
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return lines


def ceiling_markdown_lines(suite: Suite, ceil: dict[str, Any]) -> list[str]:
    """The table of reference, ceiling and headroom per task (P(>= k), 95 % intervals)."""
    if not ceil:
        return []
    lines = [
        "",
        "## Reference, clairvoyant ceiling and headroom per task",
        "",
        "P(>= k) on the test episodes, 95 % stratified-bootstrap intervals over the test maps. "
        "The ceiling is the clairvoyant planner, which knows each episode's true threat field, "
        "on the same episodes; headroom = ceiling - reference. **match-only**: headroom below "
        f"{MATCH_ONLY_HEADROOM}, where learning can at best match the planner.",
        "",
        "| task | reference | ceiling | headroom | match-only | ceiling is |",
        "|---|---|---|---|---|---|",
    ]
    for t in suite.tasks:
        if t.name not in ceil:
            continue
        c = ceil[t.name]
        lines.append(
            f"| {t.name} | {_ci(c['reference']['mean'], c['reference']['ci'])} | "
            f"{_ci(c['ceiling']['mean'], c['ceiling']['ci'])} | "
            f"{_ci(c['headroom']['mean'], c['headroom']['ci'])} | "
            f"{'**match-only**' if c['match_only'] else 'no'} | {c['bound']} |"
        )
    return lines


def _learned(task_doc: dict[str, Any]) -> bool:
    """Whether an agent's runs on a task were trained (a budget > 0; baselines have 0)."""
    return any((r.get("budget") or 0) > 0 for r in task_doc["runs"])


def headroom_markdown_lines(suite: Suite, results: dict[str, Any]) -> list[str]:
    """Per task with headroom (not match-only): the best learned agent (highest mean P(>= k) of
    its deterministic actions over seeds) against the reference, ``reference-optimize`` where
    it flew, and the ceiling: mean with its Student-t interval over seeds, the worst seed, the
    sampled actions' mean, and the share of the headroom it closed, (agent - reference) /
    (ceiling - reference)."""
    ceil = results.get("tasks", {})
    rows = []
    for t in suite.tasks:
        c = ceil.get(t.name)
        if c is None or c["match_only"]:
            continue
        best = None
        for a, d in results["agents"].items():
            td = d["tasks"].get(t.name)
            if td is not None and _learned(td) and (best is None or td["p_success"] > best[1]):
                best = (a, td["p_success"], td)
        ref, top = c["reference"]["mean"], c["ceiling"]["mean"]
        opt = results["agents"].get("reference-optimize", {}).get("tasks", {}).get(t.name)
        if best is None:
            rows.append(f"| {t.name} | {ref:.3f} | {_opt(opt)} | {top:.3f} | - | - | - | - | - |")
            continue
        a, p, td = best
        ps = [r["p_success"] for r in td["runs"]]
        _, ci = t_mean_interval(ps)
        sm = (td.get("intervals") or {}).get("sampled")
        sampled = "-" if sm is None else f"{sm['p_success']:.3f}"
        mean_ci = f"{p:.3f} " + (_UNDEFINED if ci is None else f"[{ci[0]:.3f}, {ci[1]:.3f}]")
        closed = (p - ref) / (top - ref) if top > ref else float("nan")
        rows.append(
            f"| {t.name} | {ref:.3f} | {_opt(opt)} | {top:.3f} | {a} | {mean_ci} | "
            f"{min(ps):.3f} | {sampled} | {closed:+.2f} |"
        )
    if not rows:
        return []
    return [
        "",
        "## Where learning can beat the planner: the best learned agent against the ceiling",
        "",
        "Tasks with headroom (not match-only). P(>= k) on the test episodes; the best learned "
        "agent by its mean over seeds (deterministic actions) with the 95 % Student-t interval "
        "over seeds, its worst seed and its sampled actions' mean; *closed*: (agent - "
        "reference) / (ceiling - reference), the share of the headroom it took (negative: "
        "below the reference).",
        "",
        "| task | reference | reference-optimize | ceiling | best learned | P(>=k) [95 % t] | "
        "worst seed | sampled | closed |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]


def _opt(task_doc: dict[str, Any] | None) -> str:
    return "-" if task_doc is None else f"{task_doc['p_success']:.3f}"


def leaderboard_markdown(
    suite: Suite, results: dict[str, Any], stats: dict[str, Any], figures: list[str]
) -> str:
    """The leaderboard: aggregates, per-task scores, raw measures, improvement, checksums."""
    agents = results["agents"]
    lines = [
        f"# Leaderboard: suite `{suite.name}` version {suite.version}",
        "",
        "Normalised success = the agent's P(>= k) / the Bellman-Ford reference's on the same "
        "test episodes; aggregates over tasks and seeds with 95% stratified-bootstrap "
        "intervals (Agarwal et al. 2021).",
        "",
        "## Aggregates",
        "",
        "| agent | IQM | mean | median | optimality gap | tasks | runs |",
        "|---|---|---|---|---|---|---|",
    ]
    for a, d in agents.items():
        g = d["aggregate"]
        n_runs = sum(len(t["runs"]) for t in d["tasks"].values())
        lines.append(
            f"| {a} | {_ci(g['iqm'], g['iqm_ci'])} | {_ci(g['mean'], g['mean_ci'])} | "
            f"{_ci(g['median'], stats['median_ci'][a])} | "
            f"{_ci(g['optimality_gap'], g['optimality_gap_ci'])} | {len(d['tasks'])} | {n_runs} |"
        )
    task_names = [t.name for t in suite.tasks if any(t.name in d["tasks"] for d in agents.values())]
    lines += [
        "",
        "## Normalised success per task (mean over seeds, 95% bootstrap interval)",
        "",
        *_per_task_lines(agents, task_names, "ci"),
    ]
    ceil = results.get("tasks", {})
    if ceil:
        cells = [
            "-"
            if t not in ceil or ceil[t]["ceiling_normalised"] is None
            else f"{ceil[t]['ceiling_normalised']:.2f}"
            + (" (match-only)" if ceil[t]["match_only"] else "")
            for t in task_names
        ]
        lines.append("| *ceiling (clairvoyant)* | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Normalised success per task: the Student-t interval",
        "",
        "The mean over seeds with the 95 % interval mean +- t(0.975, n - 1) s / sqrt(n) (s the "
        "standard deviation over the n seeds), beside the bootstrap interval above; "
        f"{_UNDEFINED} where a task has one seed (no spread seen).",
        "",
        *_per_task_lines(agents, task_names, "mean_ci_t"),
    ]
    lines += ceiling_markdown_lines(suite, ceil)
    lines += headroom_markdown_lines(suite, results)
    lines += [
        "",
        "## Raw measures per task (means over seeds)",
        "",
        "| task | agent | P(>=k) | P(all) | mean steps | exposure [nats] | runs |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in task_names:
        for a, d in agents.items():
            if t not in d["tasks"]:
                continue
            runs = d["tasks"][t]["runs"]
            flown = [r for r in runs if r["mean_steps"] is not None]
            if not flown:  # a recipe that cannot train on the task: scored 0
                lines.append(f"| {t} | {a} | 0 (cannot train here) | 0 | n/a | n/a | {len(runs)} |")
                continue
            steps = np.mean([r["mean_steps"] for r in flown])
            expo = np.mean([r["exposure"] for r in flown])
            lines.append(
                f"| {t} | {a} | {d['tasks'][t]['p_success']:.3f} | {d['tasks'][t]['p_all']:.3f} "
                f"| {steps:.1f} | {expo:.3f} | {len(runs)} |"
            )
    poi = stats["probability_of_improvement"]
    if poi:
        names = list(poi)
        lines += ["", "## Probability of improvement P(row > column)", ""]
        lines.append("| | " + " | ".join(names) + " |")
        lines.append("|---" * (len(names) + 1) + "|")
        for a in names:
            cells = []
            for b in names:
                v = poi[a].get(b)
                cells.append(
                    "-" if v is None else f"{v['p']:.2f} [{v['ci'][0]:.2f}, {v['ci'][1]:.2f}]"
                )
            lines.append(f"| {a} | " + " | ".join(cells) + " |")
    lines += ["", "## Tasks and test-map checksums", ""]
    lines += [
        "| task | description | budget [steps] | test maps x episodes | reference P(>=k) "
        "| sha256 (first 16) |"
    ]
    lines += ["|---|---|---|---|---|---|"]
    for t in suite.tasks:
        if t.name in task_names:
            lines.append(
                f"| {t.name} | {t.description} | {t.budget} | "
                f"{len(t.test_map_seeds())} x {t.episodes_per_map} | "
                f"{stats['reference_p_success'][t.name]:.3f} | `{t.checksum[:16]}` |"
            )
    if any(t.tier for t in suite.tasks):  # v2 on: both intervals, and the pinned configs
        lines += ["", *intervals_markdown(suite, results)]
    if stats.get("sample_efficiency"):
        lines += ["", *efficiency_markdown(stats["sample_efficiency"])]
    pinned = suite_configs(suite)
    if pinned is not None:
        lines += ["", *configs_markdown(pinned)]
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"- `{f}`" for f in figures]
    return "\n".join(lines) + "\n"


def write_outputs(out: str | os.PathLike, suite: Suite, figures: bool = True) -> dict[str, Any]:
    """Write ``results.json``, ``statistics.json``, ``marl_eval.json``, ``leaderboard.md``, the
    figures and the animations of ``out`` (every file atomically); return the results
    document."""
    out = FilePath(out)
    ref, runs = collect(out, suite)
    results = results_document(suite, ref, runs, collect_ceilings(out, suite))
    stats = statistics_document(suite, ref, runs)
    write_json(out / "results.json", results)
    write_json(out / "statistics.json", stats)
    write_json(out / MARL_EVAL, marl_eval_document(suite, ref, runs))  # marl-eval reads it
    made: list[str] = []
    if figures and runs:
        from uavthreat.rlbench.animation import write_task_animations
        from uavthreat.rlbench.figures import (
            plot_rl_aggregates,
            plot_rl_learning_curves,
            plot_rl_profiles,
            plot_rl_sample_efficiency,
        )

        plot_rl_aggregates(results, stats, out / "aggregates.png")
        plot_rl_profiles(stats, out / "profiles.png")
        made += ["aggregates.png", "profiles.png"]
        if stats["learning_curves"]:
            plot_rl_learning_curves(stats, out / "learning_curves.png")
            made.append("learning_curves.png")
        if stats["sample_efficiency"]:
            plot_rl_sample_efficiency(stats, out / "sample_efficiency.png")
            made.append("sample_efficiency.png")
        made += write_task_animations(out, suite, results, runs)
    write_text_atomic(out / "leaderboard.md", leaderboard_markdown(suite, results, stats, made))
    return results
