"""The benchmark's runs in marl-eval's JSON format (``OUT/marl_eval.json``).

InstaDeep's marl-eval (Gorsane et al. 2022, ``marl_eval.utils.data_processing_utils``:
``data_process_pipeline``, ``create_matrices_for_rliable``) reads raw experiment data as

``{environment: {task: {algorithm: {run: {"step_i": {"step_count": int, METRIC: [..]},
"absolute_metrics": {METRIC: [..]}}}}}}``

and needs it **rectangular** within an environment (its ``DiagnoseData.check_data``): the same
algorithms on every task, the same number of runs of every (algorithm, task), the same number
of steps in every run, the same metrics at every step (``step_count`` aside), no comma in an
algorithm name. :func:`marl_eval_document` writes what the benchmark measured in that shape:

* metrics (:data:`METRICS`): ``success_rate`` P(>= k) and ``normalised_score`` P(>= k) / the
  reference's, each a list of one value (a rate over many episodes, as marl-eval's win rate);
* ``absolute_metrics``: the run's final evaluation on the test maps (the scores of
  ``results.json``);
* ``step_i``: the run's learning curve (validation maps, ``step_count`` in the agent-steps of
  training at that evaluation), when every learning run of the environment has a complete
  curve with as many points. A run that does not learn (a baseline or a user policy; a recipe
  that cannot train on the task, scored 0) flies one fixed policy: its steps repeat its test
  scores at the mean step counts of the learning runs. When the learning runs' curves differ
  in length (PPO evaluates four times, DAgger once) or have undefined points, every run has
  one step, ``step_0``, its final test evaluation at the steps it trained (0 for a fixed
  policy); the curves themselves are in ``statistics.json``;
* runs ``RUN_S`` (S the seed): the seeds that every (agent, task) of the environment has (a
  failed run of a user policy leaves its seed out of that environment);
* environments: ``uavthreat-SUITE-vVERSION`` holds the tasks every agent flew; tasks that some
  agents did not fly (MAPPO flies the team tasks only) go into
  ``uavthreat-SUITE-vVERSION-without-A+B`` (A, B the agents missing there), so each
  environment is rectangular.

marl-eval lower-cases every key; agent names that differ only in case would merge there.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavthreat.rlbench.suites import Suite

__all__ = ["marl_eval_document", "environment_name", "MARL_EVAL", "METRICS"]

#: The file beside ``results.json``.
MARL_EVAL = "marl_eval.json"
#: The metrics of every step and of ``absolute_metrics``.
METRICS = ("success_rate", "normalised_score")


def environment_name(suite: Suite, missing: list[str] | None = None) -> str:
    """``uavthreat-SUITE-vVERSION``, with ``-without-A+B`` for tasks agents A, B did not fly."""
    base = f"uavthreat-{suite.name}-v{suite.version}"
    return base + ("-without-" + "+".join(missing) if missing else "")


def _point(p: float, ref: float) -> dict[str, list[float]]:
    return {"success_rate": [float(p)], "normalised_score": [float(p) / ref]}


def _complete_curve(rec: dict[str, Any]) -> list[list[float]] | None:
    """The run's learning curve if every point has a finite P and a reference P > 0."""
    curve = rec.get("learning_curve") or []
    ok = all(p is not None and ref is not None and p == p and ref > 0 for _, p, ref in curve)
    return curve if curve and ok else None


def _environment(
    tasks: list[str], agents: list[str], ref: dict[str, float], runs: dict
) -> dict[str, Any]:
    """One rectangular environment of ``agents`` on ``tasks`` (module doc)."""
    cells = [runs[a][t] for t in tasks for a in agents]
    seeds = sorted(set.intersection(*({int(r["seed"]) for r in recs} for recs in cells)))
    learning = [r for recs in cells for r in recs if r.get("learning_curve")]
    curves = [_complete_curve(r) for r in learning]
    lengths = {len(c) for c in curves if c is not None}
    with_curves = bool(learning) and None not in curves and len(lengths) == 1
    if with_curves:
        n = lengths.pop()
        grid = [int(round(np.mean([c[i][0] for c in curves]))) for i in range(n)]
    env: dict[str, Any] = {}
    for t in tasks:
        env[t] = {}
        for a in agents:
            by_seed = {int(r["seed"]): r for r in runs[a][t]}
            env[t][a] = {}
            for s in seeds:
                rec = by_seed[s]
                final = _point(rec["p_success"], ref[t])
                curve = rec.get("learning_curve") or []
                if with_curves and curve:
                    steps = [(int(x), _point(p, r)) for x, p, r in curve]
                elif with_curves:  # a fixed policy: the same scores at every step
                    steps = [(x, final) for x in grid]
                else:
                    steps = [(int(curve[-1][0]) if curve else 0, final)]
                run = {f"step_{i}": {"step_count": x, **m} for i, (x, m) in enumerate(steps)}
                run["absolute_metrics"] = final
                env[t][a][f"RUN_{s}"] = run
    return env


def marl_eval_document(suite: Suite, ref: dict[str, float], runs: dict) -> dict[str, Any]:
    """``marl_eval.json`` of the scored runs ``runs`` (``{agent: {task: [records]}}``, as
    :func:`~uavthreat.rlbench.outputs.collect` gives them) normalised by ``ref`` (module doc).
    """
    agents = list(runs)
    groups: dict[tuple[str, ...], list[str]] = {}
    for t in suite.tasks:
        flown = tuple(a for a in agents if t.name in runs[a])
        if flown:
            groups.setdefault(flown, []).append(t.name)
    doc: dict[str, Any] = {}
    for flown, tasks in groups.items():
        env = _environment(tasks, list(flown), ref, runs)
        if any(env[t][a] for t in tasks for a in flown):  # some seed common to every cell
            doc[environment_name(suite, [a for a in agents if a not in flown])] = env
    return doc
