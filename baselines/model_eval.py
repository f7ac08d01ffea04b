"""A trained model against the reference and the random policy, on the model's own mission.

:func:`evaluate_model` reloads a model written by ``uavthreat train`` (and its
``config.json``), rebuilds the mission (the training scenario, its held-out maps, or a given
scenario) and plays the model, the Bellman-Ford reference and uniformly random legal moves
through :func:`uavthreat_env.evaluation.evaluate_policy` on the same episode seeds;
:func:`report_summary` is the JSON entry of one policy. The command is
:mod:`baselines.commands.evaluate`.
"""

from __future__ import annotations

from typing import Any

from uavthreat_env.evaluation import MissionReport

__all__ = ["report_summary", "evaluate_model"]


def report_summary(report: MissionReport) -> dict[str, Any]:
    """The JSON entry of one policy: ``p_at_least_1``, ``p_all``, ``mean_steps``, ``episodes``."""
    m = report.n_uavs
    return {
        "p_at_least_1": report.p_at_least(1),
        "p_all": report.p_all,
        "mean_steps": float(report.mean_flight_time),
        "episodes": int(report.episodes),
        "p_at_least_1_ci": list(report.interval(1)),
        "p_all_ci": list(report.interval(m)),
        "n_uavs": m,
    }


def evaluate_model(
    model_path: str,
    episodes: int = 100,
    seed: int = 0,
    scenario: Any = None,
    deterministic: bool = True,
) -> dict[str, MissionReport]:
    """Reports of the model, the reference and the random policy on the model's mission."""
    from .train import RandomPolicy, SB3Policy, evaluate_agent, load_agent, reference_policy

    model, config = load_agent(model_path)
    return {
        "model": evaluate_agent(
            SB3Policy(model, deterministic=deterministic, seed=seed),
            config,
            episodes,
            seed,
            scenario=scenario,
        ),
        "reference": evaluate_agent(
            reference_policy(), config, episodes, seed, scenario=scenario, observation="grid"
        ),
        "random": evaluate_agent(RandomPolicy(seed), config, episodes, seed, scenario=scenario),
    }
