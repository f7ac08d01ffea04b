"""``uavthreat benchmark-rl``: random, reference and trained agents side by side (issue 6).

``uavthreat benchmark-rl --model DIR [--model DIR ...] --out OUT`` evaluates, on the §8 scenario
(``paper``, with each model's team size) and on held-out random maps (``random-areas`` with map
seeds ``--eval-seeds``, disjoint from every model's training seeds), the random policy, the
Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`, Eq. 6 / §7) and every
trained model with a matching team size, all through
:func:`uavthreat_env.evaluation.evaluate_policy` on the same episode seeds.

Each model is evaluated twice: with its most probable action (deterministic, as SB3 evaluates)
and sampling its action distribution (``(sampled)``; reproducible, from a seeded generator).
Reported per (mission, policy): P(at least one arrives) and P(all arrive) with 95 % Wilson
intervals, the mean steps flown per UAV with a 95 % t interval over ``--batches`` batch means
(independent batches of episodes, or of maps), and P(>= 1) as a fraction of the reference's.
Writes ``OUT/benchmark_rl.md`` (the markdown table), ``OUT/benchmark_rl.json`` and
``OUT/benchmark_rl.png`` (P(>= 1) per mission and policy, with the intervals).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from typing import Any

import numpy as np

from uavthreat_env.evaluation import MissionReport

from .cli_common import markdown_table, positive_int, prepare_out_dir, write_json

__all__ = ["add_parser", "run", "benchmark", "evaluate_batches", "DEFAULT_EVAL_SEEDS"]

#: Held-out random maps (far from the training ranges of bench_rl.py, 0:100000).
DEFAULT_EVAL_SEEDS = (1_000_000, 1_000_050)


def evaluate_batches(
    policy_factory: Any, config: Any, episodes: int, batches: int, seed: int, observation=None
) -> tuple[MissionReport, list[float]]:
    """Pooled report and per-batch mean steps of ``batches`` independent evaluations.

    On a fixed map the batches are episode seeds ``seed + 1000 b``; on held-out maps they are
    disjoint groups of the maps of :func:`baselines.train.evaluation_maps`. ``policy_factory(b)``
    makes the policy of batch b (a stochastic policy gets its own seed per batch, so batches
    are independent).
    """
    from .train import combine_reports, evaluate_agent, evaluation_maps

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
    return (float(x.mean() - half), float(x.mean() + half))


def _missions(configs: list[Any], eval_seeds: tuple[int, int]) -> list[tuple[str, Any]]:
    """(label, base config) of every mission: §8 and held-out maps, per team size."""
    from .train import TrainConfig

    out = []
    for m, reward, k in sorted({(c.n_uavs, c.reward, c.k) for c in configs}):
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
    from .train import RandomPolicy, SB3Policy, load_agent, reference_policy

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
            if (cfg.n_uavs, cfg.reward, cfg.k) != (mission.n_uavs, mission.reward, mission.k):
                continue
            mcfg = _for_mission(cfg, mission)
            for det in (True, False) if sampled else (True,):
                rep, means = evaluate_batches(
                    lambda b, model=model, det=det: SB3Policy(
                        model, deterministic=det, seed=seed + 7919 * b
                    ),
                    mcfg,
                    episodes,
                    batches,
                    seed,
                )
                rows.append(_row(label, name if det else f"{name} (sampled)", rep, means, p_ref))
    return rows


def figure(rows: list[dict[str, Any]], path: Any) -> None:
    """Grouped bars of P(>= 1) with 95 % intervals, one group per mission."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavthreat_env.atomic import atomic_write

    missions = list(dict.fromkeys(r["mission"] for r in rows))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(6, 2.2 * len(missions)), 4))
    width = 0.8 / max(len(policies), 1)
    for p_i, pol in enumerate(policies):
        xs, ys, err = [], [], [[], []]
        for m_i, mis in enumerate(missions):
            for r in rows:
                if r["mission"] == mis and r["policy"] == pol:
                    lo, hi = (float(v) for v in r["P(>=1) 95%"].strip("[]").split(","))
                    xs.append(m_i + p_i * width)
                    ys.append(r["P(>=1)"])
                    err[0].append(max(r["P(>=1)"] - lo, 0.0))
                    err[1].append(max(hi - r["P(>=1)"], 0.0))
        ax.bar(xs, ys, width, yerr=err, capsize=3, label=pol)
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(missions))])
    ax.set_xticklabels(missions, fontsize=8)
    ax.set_ylabel("P(at least one UAV arrives)")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)


def _seed_range(text: str) -> tuple[int, int]:
    from .train import seed_range

    return seed_range(text)


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "benchmark-rl",
        help="random, reference and trained agents on the §8 map and held-out random maps",
        description=(
            "Evaluate the random policy, the Bellman-Ford reference and trained models (from "
            "'uavthreat train') on the §8 scenario and on held-out random maps; write a "
            "markdown table, a JSON file and a figure to --out."
        ),
    )
    p.add_argument(
        "--model",
        dest="models",
        action="append",
        default=[],
        metavar="DIR",
        help="a training run (DIR or DIR/model.zip), repeatable",
    )
    p.add_argument(
        "--name",
        dest="names",
        action="append",
        default=[],
        help="label of each --model in the table (same order)",
    )
    p.add_argument("--episodes", type=positive_int, default=200)
    p.add_argument(
        "--batches",
        type=positive_int,
        default=10,
        help="independent batches for the interval of the mean steps",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-seeds", type=_seed_range, default=DEFAULT_EVAL_SEEDS, metavar="LO:HI")
    p.add_argument(
        "--no-sampled",
        action="store_true",
        help="only the deterministic evaluation of the models (no sampled rows)",
    )
    p.add_argument("--out", required=True)


def run(args: argparse.Namespace) -> int:
    if not args.models:
        raise ValueError("no --model given: pass at least one training run (DIR/model.zip).")
    if args.names and len(args.names) != len(args.models):
        raise ValueError(
            f"{len(args.names)} --name for {len(args.models)} --model: give one name per model or none."
        )
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed} is negative: give a seed >= 0.")
    out = prepare_out_dir(args.out)
    rows = benchmark(
        args.models,
        args.episodes,
        args.batches,
        args.seed,
        args.eval_seeds,
        args.names or None,
        sampled=not args.no_sampled,
    )
    table = markdown_table(rows)
    from uavthreat_env.atomic import write_text_atomic

    write_text_atomic(out / "benchmark_rl.md", table + "\n")
    write_json(
        out / "benchmark_rl.json",
        [
            {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in rows
        ],
    )
    figure(rows, out / "benchmark_rl.png")
    print(table)
    return 0
