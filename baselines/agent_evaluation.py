"""Evaluating an agent on the mission of a :class:`~baselines.training.train_config.TrainConfig`.

:func:`evaluation_maps` (the fixed map, or held-out random maps) and :func:`evaluate_agent`
(:func:`uavthreat_env.evaluation.evaluate_policy` on each, pooled), used during training, by
``uavthreat evaluate`` and by ``uavthreat benchmark-rl``.
"""

from __future__ import annotations

from typing import Any

from baselines.training.sim_options import RunConfig
from baselines.training.train_config import TrainConfig
from uavthreat_env.evaluation import MissionReport, combine_reports, evaluate_policy
from uavthreat_env.sim import resolve_scenario
from uavthreat_env.validation import check_int, check_seed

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


def _check_maps(maps: object) -> None:
    """``maps`` as :func:`evaluation_maps` gives them: a non-empty list of (seed, episodes)."""
    what = "give a non-empty list of (map seed or None, episodes >= 1) pairs"
    if not isinstance(maps, (list, tuple)) or not maps:
        raise ValueError(f"maps={maps!r} is not a list of map pairs: {what}.")
    for i, pair in enumerate(maps):
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2):
            raise ValueError(f"maps[{i}]={pair!r} is not a (map seed, episodes) pair: {what}.")
        check_seed(f"maps[{i}][0]", pair[0])
        check_int(f"maps[{i}][1]", pair[1], 1, hint=what)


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
    if not isinstance(config, RunConfig):
        raise ValueError(
            f"config={config!r} is not a TrainConfig: give the run's config (load_agent(DIR) "
            "returns it) or TrainConfig(...)."
        )
    kw = config.env_kwargs(observation)
    if scenario is not None:
        return evaluate_policy(scenario, policy, episodes, seed=seed, **kw)
    seed = check_int("seed", seed, 0)
    pairs = evaluation_maps(config, check_int("episodes", episodes, 1)) if maps is None else maps
    _check_maps(pairs)
    reports = []
    for i, (map_seed, n) in enumerate(pairs):
        params = dict(config.scenario_kwargs)
        if map_seed is not None:
            params["seed"] = map_seed
        sc = resolve_scenario(config.scenario, **params)
        if hasattr(policy, "reset"):
            policy.reset()
        reports.append(evaluate_policy(sc, policy, n, seed=seed + i, **kw))
    return combine_reports(reports) if len(reports) > 1 else reports[0]
