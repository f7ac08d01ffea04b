"""Evaluating an agent on the mission of a :class:`~baselines.training.train_config.TrainConfig`.

:func:`evaluation_maps` (the fixed map, or held-out random maps) and :func:`evaluate_agent`
(:func:`uavthreat_env.evaluation.evaluate_policy` on each, pooled), used during training, by
``uavthreat evaluate`` and by ``uavthreat benchmark-rl``.
"""

from __future__ import annotations

from typing import Any

from baselines.training.train_config import TrainConfig
from uavthreat_env.evaluation import MissionReport, combine_reports, evaluate_policy
from uavthreat_env.sim import resolve_scenario

__all__ = ["evaluation_maps", "range_maps", "evaluate_agent"]


def evaluation_maps(config: TrainConfig, episodes: int) -> list[tuple[int | None, int]]:
    """``(map seed, episodes)`` pairs of an evaluation: the fixed map, or up to ``episodes``
    held-out maps from ``config.eval_seeds`` with the episodes spread evenly over them."""
    if config.eval_seeds is None:
        return [(None, episodes)]
    return range_maps(config.eval_seeds, episodes)


def range_maps(seeds: tuple[int, int], episodes: int) -> list[tuple[int | None, int]]:
    """``(map seed, episodes)`` pairs: up to ``episodes`` maps of ``seeds`` (lo, hi), the
    episodes spread evenly over them."""
    lo, hi = seeds
    n_maps = min(episodes, hi - lo)
    base, extra = divmod(episodes, n_maps)
    return [(lo + i, base + (1 if i < extra else 0)) for i in range(n_maps)]


def evaluate_agent(
    policy: Any,
    config: TrainConfig,
    episodes: int,
    seed: int = 0,
    *,
    scenario: Any = None,
    observation: str | None = None,
    maps: list[tuple[int | None, int]] | None = None,
) -> MissionReport:
    """Evaluate ``policy`` on the mission of ``config`` through :func:`evaluate_policy`.

    ``scenario`` (a Scenario or a name) replaces the config's mission; otherwise the fixed map,
    or the held-out maps of ``config.eval_seeds`` (pooled). ``observation`` overrides the env's
    observation (``"grid"`` for the reference planner: the dynamics are the same). ``maps``
    gives the ``(map seed, episodes)`` pairs explicitly (default :func:`evaluation_maps`).
    """

    kw = config.env_kwargs(observation)
    if scenario is not None:
        return evaluate_policy(scenario, policy, episodes, seed=seed, **kw)
    reports = []
    pairs = evaluation_maps(config, episodes) if maps is None else maps
    for i, (map_seed, n) in enumerate(pairs):
        params = dict(config.scenario_kwargs)
        if map_seed is not None:
            params["seed"] = map_seed
        sc = resolve_scenario(config.scenario, **params)
        if hasattr(policy, "reset"):
            policy.reset()
        reports.append(evaluate_policy(sc, policy, n, seed=seed + i, **kw))
    return combine_reports(reports) if len(reports) > 1 else reports[0]
