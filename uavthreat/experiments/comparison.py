"""Team routing strategies for m UAVs compared on one map, exact and Monte Carlo (paper §7, §9).

For each strategy of :mod:`planners.team.strategies` (``same``, ``sequential-penalty``,
``disjoint``, ``optimize``) :func:`compare_strategies` plans the team's paths on the scenario
and evaluates them with :func:`uavthreat.experiments.strategy_eval.evaluate_strategy`: exactly
(:func:`uavthreat_env.evaluation.exact_report`) and flown ``episodes`` times on the batched
simulator (:func:`uavthreat_env.evaluation.monte_carlo`, 95% Wilson intervals).
:func:`write_outputs` writes ``compare.csv``, ``compare.json`` and ``compare.png`` (the map with
every strategy's paths and a bar chart of the distribution of the number of arrivals,
:func:`uavthreat.experiments.figures.plot_comparison`), each atomically. The ``uavthreat compare`` command
is :mod:`uavthreat.cli.compare`.

On a map that changes during the flight (scripted events, moving threats, patrols) the exact
figure does not apply: as in ``uavthreat sweep``, it is omitted (``exact`` None, the exact
columns left out of the table, the reason in the row's ``note``) and only Monte Carlo measures
the strategies. The same holds for a team whose joint state space is too large to evaluate
exactly.
"""

from __future__ import annotations

from pathlib import Path as FilePath

from planners.team.strategies import STRATEGIES
from uavthreat.experiments.figures import plot_comparison
from uavthreat.experiments.paper_demo.section import DemoSection
from uavthreat.experiments.strategy_eval import (
    DEFAULT_C,
    StrategyResult,
    evaluate_strategy,
    shared_cells,
)
from uavthreat_env.atomic import prepare_out_dir, write_csv, write_json
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import paper_section8
from uavthreat_env.validation import check_count, check_int

__all__ = [
    "DEFAULT_C",
    "StrategyResult",
    "check_strategies",
    "compare_strategies",
    "result_rows",
    "plot_comparison",
    "write_outputs",
    "compare_demo_step",
]


def check_strategies(strategies: object) -> None:
    """``strategies`` a list of distinct names of :data:`STRATEGIES`, else a ValueError."""
    if isinstance(strategies, str) or not isinstance(strategies, (list, tuple)):
        raise ValueError(
            f"strategies={strategies!r} is not a list of strategy names: give e.g. "
            f"[{strategies!r}] (some of {STRATEGIES})."
        )
    twice = sorted({s for s in strategies if list(strategies).count(s) > 1}, key=str)
    if twice:
        raise ValueError(f"strategies names {twice[0]!r} twice: name each strategy once.")
    for s in strategies:
        if s not in STRATEGIES:
            raise ValueError(f"strategy {s!r} is unknown: use some of {STRATEGIES}.")


def compare_strategies(
    scenario: Scenario,
    n_uavs: int,
    k: int = 1,
    episodes: int = 0,
    *,
    seed: int | None = 0,
    c: float = DEFAULT_C,
    strategies: tuple[str, ...] | list[str] = STRATEGIES,
    progress: bool | None = None,
    chunk_size: int | None = None,
) -> list[StrategyResult]:
    """Plan and evaluate every strategy on ``scenario``; ``episodes = 0`` skips Monte Carlo.

    A strategy that has no paths (``disjoint`` with too few disjoint routes) is kept with
    its ``error`` message instead of failing the comparison. Monte Carlo of every strategy
    uses the same ``seed`` (and ``chunk_size``, the episodes simulated together; default:
    the one of :func:`uavthreat_env.evaluation.monte_carlo`). On a map that changes during
    the flight the exact figure is omitted (see the module docstring).
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r} is not a Scenario.")
    check_strategies(strategies)
    episodes = check_count(
        "episodes", episodes, 0, hint="give an int >= 0 (0 = exact evaluation only)"
    )
    if chunk_size is not None:
        check_int("chunk_size", chunk_size, lo=1, hint="give the Monte Carlo episodes per batch")
    return [
        evaluate_strategy(
            scenario,
            strategy,
            n_uavs,
            k,
            c=c,
            episodes=episodes,
            seed=seed,
            chunk_size=chunk_size,
            progress=progress,
        )
        for strategy in strategies
    ]


def result_rows(results: list[StrategyResult], k: int) -> list[dict]:
    """Table rows: exact and Monte Carlo P(all), P(>= 1), P(>= k) with 95% Wilson intervals.

    Exact columns are left out of a row without an exact figure (its ``note`` says why).
    """
    rows = []
    for r in results:
        row: dict = {"strategy": r.strategy}
        if r.paths is None:
            row["note"] = "no paths: " + r.error.split(":")[0]
            rows.append(row)
            continue
        m = len(r.paths)
        columns = [("P(all)", m), ("P(>=1)", 1)] + ([(f"P(>={k})", k)] if 1 < k < m else [])
        for label, kk in columns:  # P(>=k) is P(>=1) for k = 1 and P(all) for k = m
            if r.exact is not None:
                row[f"{label} exact"] = r.exact.p_at_least(kk)
            if r.monte_carlo is not None:
                lo, hi = r.monte_carlo.interval(kk)
                row[f"{label} MC"] = r.monte_carlo.p_at_least(kk)
                row[f"{label} 95% CI"] = f"[{lo:.4f}, {hi:.4f}]"
        if r.exact is not None:
            row["P(none) exact"] = r.exact.p_none
        row["mean moves"] = r.mean_moves
        row["shared cells"] = shared_cells(r.paths)
        row["plan s"] = round(r.plan_seconds, 3)
        if r.note:
            row["note"] = r.note
        rows.append(row)
    return rows


def write_outputs(
    out_dir: FilePath, scenario: Scenario, results: list[StrategyResult], k: int, meta: dict
) -> list[str]:
    """Write compare.csv, compare.json and compare.png (atomically); return their names."""
    rows = result_rows(results, k)
    write_csv(out_dir / "compare.csv", rows)
    data = {
        **meta,
        "strategies": [
            {
                "strategy": r.strategy,
                "error": r.error or None,
                "paths": None if r.paths is None else [p.cells.tolist() for p in r.paths],
                "exact": None if r.exact is None else r.exact.to_dict(),
                "monte_carlo": None if r.monte_carlo is None else r.monte_carlo.to_dict(),
                "plan_seconds": r.plan_seconds,
                "note": r.note or None,
            }
            for r in results
        ],
    }
    write_json(out_dir / "compare.json", data)
    plot_comparison(scenario, results, k, out=out_dir / "compare.png")
    return ["compare.csv", "compare.json", "compare.png"]


# --------------------------------------------------------------------------- demo step
def compare_demo_step(out_dir: FilePath, seed: int = 0) -> list[DemoSection]:
    """Demo step: the strategy comparison on the §8 map (3 UAVs, k = 1, latent, 20,000 episodes)."""
    sc = paper_section8(seed, model="latent", n_uavs=3)
    sub = prepare_out_dir(out_dir / "compare")
    results = compare_strategies(sc, 3, 1, 20000, seed=seed, c=DEFAULT_C, progress=False)
    files = write_outputs(
        sub, sc, results, 1, {"scenario": "paper", "n_uavs": 3, "k": 1, "c": DEFAULT_C}
    )
    notes = (
        f"Three UAVs, mission = at least one arrives, `latent` model, c = {DEFAULT_C:g}: exact "
        "evaluation and 20,000 Monte Carlo episodes on the batched simulator (95% Wilson intervals). "
        "Diverse paths lower P(none arrives) and also P(all arrive) (§7). "
        "`uavthreat compare --help` for more."
    )
    return [
        DemoSection(
            "Team strategies (§7, §9)",
            result_rows(results, 1),
            [f"compare/{f}" for f in files],
            notes,
        )
    ]
