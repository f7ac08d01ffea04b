"""Random, reference and trained agents side by side on the §8 map and held-out random maps.

:func:`benchmark` evaluates, on the §8 scenario (``paper``, with each model's team size) and on
held-out random maps (``random-areas`` with map seeds disjoint from every model's training
seeds), the random policy, the Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`,
Eq. 6 / §7) and every trained model with a matching team size, all through
:func:`uavthreat_env.evaluation.evaluate_policy` on the same episode seeds, and returns the rows
of the table (P(>= 1) and P(all) with 95 % Wilson intervals, mean steps with a 95 % t interval
over independent batches, P(>= 1) as a fraction of the reference's). The figure is
:func:`uavthreat.rlbench.figures.plot_benchmark_rl`; the command ``uavthreat benchmark-rl --model`` is
:mod:`uavthreat.cli.benchmark_rl`. The benchmark protocol (frozen suites, many seeds,
aggregate scores with intervals, ``uavthreat benchmark-rl --suite``) is :mod:`uavthreat.rlbench`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from uavthreat.experiments.model_eval import check_model_config
from uavthreat.rlbench.figures import plot_benchmark_rl
from uavthreat_env.evaluation import MissionReport

__all__ = ["benchmark", "evaluate_batches", "figure", "DEFAULT_EVAL_SEEDS"]

#: Held-out random maps (far from the training ranges of bench_rl.py, 0:100000).
DEFAULT_EVAL_SEEDS = (1_000_000, 1_000_050)


def evaluate_batches(
    policy_factory: Any, config: Any, episodes: int, batches: int, seed: int, observation=None
) -> tuple[MissionReport, list[float]]:
    """Pooled report and per-batch mean steps of ``batches`` independent evaluations.

    On a fixed map the batches are episode seeds ``seed + 1000 b``; on held-out maps they are
    disjoint groups of the maps of :func:`baselines.agent_evaluation.evaluation_maps`. ``policy_factory(b)``
    makes the policy of batch b (a stochastic policy gets its own seed per batch, so batches
    are independent).
    """
    from baselines.agent_evaluation import evaluate_agent, evaluation_maps
    from uavthreat_env.report import combine_reports

    batches = max(1, min(batches, episodes))
    reports = []
    if config.eval_seeds is None:
        sizes = [episodes // batches + (1 if b < episodes % batches else 0) for b in range(batches)]
        for b, n in enumerate(sizes):
            reports.append(
                evaluate_agent(
                    policy_factory(b), config, n, seed=seed + 1000 * b, observation=observation
                )
            )
    else:
        pairs = evaluation_maps(config, episodes)
        groups = np.array_split(np.arange(len(pairs)), min(batches, len(pairs)))
        for b, idx in enumerate(groups):
            reports.append(
                evaluate_agent(
                    policy_factory(b),
                    config,
                    int(sum(pairs[i][1] for i in idx)),
                    seed=seed + 1000 * b,
                    observation=observation,
                    maps=[pairs[i] for i in idx],
                )
            )
    return combine_reports(reports), [r.mean_flight_time for r in reports]


def _t_interval(means: list[float]) -> tuple[float, float]:
    x = np.asarray(means, dtype=np.float64)
    if x.size < 2:
        return (float("nan"), float("nan"))
    from scipy.stats import t

    half = float(t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return (max(0.0, float(x.mean() - half)), float(x.mean() + half))  # no negative steps


def _missions(configs: list[Any], eval_seeds: tuple[int, int]) -> list[tuple[str, Any]]:
    """(label, base config) of every mission: §8 and held-out maps, per team size."""
    from baselines.training.train_config import TrainConfig

    out = []
    for m, reward, k in sorted({(c.sim.n_uavs, c.sim.reward, c.sim.k) for c in configs}):
        base = TrainConfig(scenario="paper", n_uavs=m, reward=reward, k=k)
        out.append((f"paper (§8), {m} UAV", base))
        lo, hi = eval_seeds
        train = (0, lo) if lo > 0 else (hi, hi + 1)
        held = replace(base, scenario="random-areas", train_seeds=train, eval_seeds=eval_seeds)
        out.append((f"held-out maps {lo}:{hi}, {m} UAV", held))
    return out


def _for_mission(model_cfg: Any, mission: Any) -> Any:
    """The model's config (observation, team, reward) on ``mission``'s maps."""
    return replace(
        model_cfg,
        scenario=mission.scenario,
        scenario_kwargs=dict(mission.scenario_kwargs),
        train_seeds=mission.train_seeds,
        eval_seeds=mission.eval_seeds,
    )


def _first_map(config: Any) -> Any:
    """The first map a mission's evaluation flies (the fixed map, or its first held-out one)."""
    from uavthreat_env.sim import resolve_scenario

    kwargs = dict(config.scenario_kwargs)
    if config.eval_seeds is not None:
        kwargs["seed"] = config.eval_seeds[0]
    return resolve_scenario(config.scenario, **kwargs)


def _row(mission: str, name: str, rep: MissionReport, means: list[float], ref: float | None):
    lo1, hi1 = rep.interval(1)
    loa, hia = rep.interval(rep.n_uavs)
    lo_s, hi_s = _t_interval(means)
    p1 = rep.p_at_least(1)
    return {
        "mission": mission,
        "policy": name,
        "P(>=1)": p1,
        "P(>=1) 95%": f"[{lo1:.3f}, {hi1:.3f}]",
        "P(all)": rep.p_all,
        "P(all) 95%": f"[{loa:.3f}, {hia:.3f}]",
        "mean steps": rep.mean_flight_time,
        "steps 95%": "n/a" if math.isnan(lo_s) else f"[{lo_s:.1f}, {hi_s:.1f}]",
        "vs reference": (p1 / ref) if ref else float("nan"),
        "episodes": rep.episodes,
    }


def benchmark(
    model_dirs: list[str],
    episodes: int = 200,
    batches: int = 10,
    seed: int = 0,
    eval_seeds: tuple[int, int] = DEFAULT_EVAL_SEEDS,
    names: list[str] | None = None,
    sampled: bool = True,
) -> list[dict[str, Any]]:
    """Rows of the benchmark table (see the module doc).

    Every model is evaluated with its most probable action (SB3's deterministic evaluation)
    and, with ``sampled``, also sampling its action distribution (row ``"<name> (sampled)"``):
    a deterministic policy can cycle where its stochastic version does not.
    """
    from baselines.agents import RandomPolicy, agent_policy, load_agent, reference_policy
    from uavthreat.experiments.generalisation import model_for_maps

    for d in model_dirs:
        check_model_config(d)  # a config.json without its mission is refused, naming the key
    agents = [load_agent(d) for d in model_dirs]
    names = names or [f"{c.algo} ({d})" for d, (_, c) in zip(model_dirs, agents, strict=True)]
    for (_, c), d in zip(agents, model_dirs, strict=True):
        if (
            c.train_seeds is not None
            and c.train_seeds[0] < eval_seeds[1]
            and eval_seeds[0] < c.train_seeds[1]
        ):
            raise ValueError(
                f"--eval-seeds {eval_seeds[0]}:{eval_seeds[1]} overlap the training maps "
                f"{c.train_seeds[0]}:{c.train_seeds[1]} of {d}: choose held-out seeds."
            )
    rows: list[dict[str, Any]] = []
    for label, mission in _missions([c for _, c in agents], eval_seeds):
        rand, rand_means = evaluate_batches(
            lambda b: RandomPolicy(seed + 7919 * b), mission, episodes, batches, seed
        )
        ref, ref_means = evaluate_batches(
            lambda b: reference_policy(), mission, episodes, batches, seed, observation="grid"
        )
        p_ref = ref.p_at_least(1)
        rows.append(_row(label, "random", rand, rand_means, p_ref))
        rows.append(_row(label, "reference (Bellman-Ford)", ref, ref_means, p_ref))
        for name, (model, cfg) in zip(names, agents, strict=True):
            team = (mission.sim.n_uavs, mission.sim.reward, mission.sim.k)
            if (cfg.sim.n_uavs, cfg.sim.reward, cfg.sim.k) != team:
                continue
            mcfg = _for_mission(cfg, mission)
            # a map-wide network rebuilt for the mission's maps, as `uavthreat evaluate` does
            fit = model_for_maps(model, mcfg, _first_map(mcfg))
            for det in (True, False) if sampled else (True,):
                rep, means = evaluate_batches(
                    lambda b, fit=fit, cfg=cfg, det=det: agent_policy(
                        fit, cfg, deterministic=det, seed=seed + 7919 * b
                    ),
                    mcfg,
                    episodes,
                    batches,
                    seed,
                )
                rows.append(_row(label, name if det else f"{name} (sampled)", rep, means, p_ref))
    return rows


#: The benchmark's figure, :func:`uavthreat.rlbench.figures.plot_benchmark_rl` (its former name here).
figure = plot_benchmark_rl
