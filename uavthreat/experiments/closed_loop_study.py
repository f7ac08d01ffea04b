"""The closed-loop mission's measurements: the adaptive and the open-loop reference, agents.

On the ``closed-loop`` scenario (:mod:`uavthreat_env.scenarios.closed_loop_mission`) the commanders'
belief takes in every loss (``loss_evidence``, Eq. 1) and the UAVs take off one after another
(``launch_interval``). Two references fly it:

* **adaptive**: :class:`~baselines.reference.ReferencePolicy` bound to the environment; it
  replans every UAV whenever the observed belief changes, i.e. after each loss;
* **open loop**: the same policy on the same mission with ``loss_evidence=False``: the belief
  never changes, so every UAV flies the plan made at the start (the launch times and the truth
  are the same; only the information differs). Its outcome is also exact:
  :func:`open_loop_exact` (Eq. 3 over the shared presences, :func:`uavthreat_env.evaluation.exact_report` of those plans).

:func:`reference_reports` measures both, :func:`agent_reports` a trained model (deterministic
and sampled actions), :func:`mean_arrivals` gives the expected arrivals with a 95% interval and
:func:`seed_summary` the mean over training seeds with a t interval and the worst seed
(``benchmarks/bench_closed_loop.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

import uavthreat_env
from baselines.reference import REFERENCE_STRATEGIES, ReferencePolicy
from uavthreat_env.evaluation import MissionReport, evaluate_policy, exact_report
from uavthreat_env.scenario import Scenario
from uavthreat_env.sim import resolve_scenario
from uavthreat_env.validation import check_choice

__all__ = [
    "MISSION",
    "OPEN_LOOP",
    "reference_reports",
    "open_loop_exact",
    "agent_reports",
    "mean_arrivals",
    "seed_summary",
]

MISSION = "closed-loop"
#: The environment options that make the mission open loop (the plan is never revised).
OPEN_LOOP: dict[str, Any] = {"loss_evidence": False}

# two-sided 97.5% Student t quantiles by degrees of freedom (scipy is not a dependency)
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}


def _scenario(scenario: Scenario | str) -> Scenario:
    return resolve_scenario(scenario)


def reference_reports(
    scenario: Scenario | str = MISSION,
    episodes: int = 1000,
    seed: int = 0,
    strategy: str = "same",
    **env_kwargs: Any,
) -> dict[str, MissionReport]:
    """``{"adaptive": report, "open-loop": report}`` of :class:`ReferencePolicy` (``strategy``).

    Both are :func:`~uavthreat_env.evaluation.evaluate_policy` runs of ``episodes`` episodes
    with the same seeds (so the same threat fields), on the ``"grid"`` observation;
    ``env_kwargs`` are further environment options (e.g. ``n_uavs``).
    """
    check_choice("strategy", strategy, REFERENCE_STRATEGIES)
    sc = _scenario(scenario)
    out = {}
    for name, extra in (("adaptive", {}), ("open-loop", OPEN_LOOP)):
        env = uavthreat_env.parallel_env(scenario=sc, observation="grid", **env_kwargs, **extra)
        policy = ReferencePolicy(strategy=strategy, env=env)
        out[name] = evaluate_policy(env, policy, episodes, seed=seed)
    return out


def open_loop_exact(
    scenario: Scenario | str = MISSION, strategy: str = "same", n_uavs: int | None = None
) -> MissionReport:
    """The exact outcome of the open-loop reference: its start plans under Eq. 3 and the
    shared latent presences (:func:`~uavthreat_env.evaluation.exact_report`). With static
    threats a fixed path meets the same cells whatever its take-off time."""
    check_choice("strategy", strategy, REFERENCE_STRATEGIES)
    sc = _scenario(scenario)
    env = uavthreat_env.parallel_env(scenario=sc, observation="grid", n_uavs=n_uavs, **OPEN_LOOP)
    policy = ReferencePolicy(strategy=strategy, env=env)
    obs, _ = env.reset(seed=0)
    policy.predict(obs)
    paths = [policy.initial_paths[a] for a in env.possible_agents]
    return exact_report(sc.risk, paths)


def agent_reports(
    run_dir: str, episodes: int = 1000, seed: int = 0, scenario: Scenario | str | None = None
) -> dict[str, MissionReport]:
    """``{"deterministic": report, "sampled": report}`` of the model trained in ``run_dir``
    (``uavthreat train``) on its mission, or on ``scenario`` if given."""
    from baselines.agent_evaluation import evaluate_agent
    from baselines.agents import SB3Policy, load_agent

    model, config = load_agent(run_dir)
    out = {}
    for name, det in (("deterministic", True), ("sampled", False)):
        policy = SB3Policy(model, deterministic=det, seed=seed)
        out[name] = evaluate_agent(policy, config, episodes, seed, scenario=scenario)
    return out


def mean_arrivals(report: MissionReport, confidence: float = 0.95) -> tuple[float, float, float]:
    """Expected number of arrivals and its normal-approximation interval (from the counts).

    An exact report (no episodes) gives a zero-width interval.
    """
    dist = np.asarray(report.distribution, dtype=np.float64)
    k = np.arange(dist.size)
    mean = float(dist @ k)
    n = int(report.episodes or 0)
    if n <= 1:
        return mean, mean, mean
    var = float(dist @ (k - mean) ** 2) * n / (n - 1)
    z = {0.95: 1.959963984540054, 0.99: 2.5758293035489004}.get(confidence)
    if z is None:
        raise ValueError(f"confidence={confidence!r}: give 0.95 or 0.99.")
    half = z * math.sqrt(var / n)
    return mean, mean - half, mean + half


def seed_summary(values: Sequence[float]) -> dict[str, float]:
    """Mean over seeds with a 95% Student t interval, and the worst (smallest) value."""
    v = np.asarray(list(values), dtype=np.float64)
    if v.size == 0:
        raise ValueError("values is empty: give one value per training seed.")
    mean = float(v.mean())
    if v.size == 1:
        return {"mean": mean, "low": mean, "high": mean, "worst": mean, "n": 1}
    t = _T975.get(v.size - 1, 1.96)
    half = t * float(v.std(ddof=1)) / math.sqrt(v.size)
    return {
        "mean": mean,
        "low": mean - half,
        "high": mean + half,
        "worst": float(v.min()),
        "n": int(v.size),
    }
