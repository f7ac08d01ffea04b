"""``uavthreat compare``: routing strategies for m UAVs, exact and Monte Carlo (paper §7, §9).

For each strategy of :mod:`planners.strategies` (``same``, ``sequential-penalty``,
``disjoint``, ``optimize``) the team's paths are planned on the scenario, evaluated exactly
(:func:`uavthreat_env.evaluation.exact_outcome`) and flown ``--episodes`` times on the
batched simulator (:func:`uavthreat_env.evaluation.monte_carlo`, 95% Wilson intervals).
Prints a table and writes ``compare.csv``, ``compare.json`` and ``compare.png`` (the map with
every strategy's paths, and a bar chart of the distribution of the number of arrivals) into
``--out``, each atomically.

Example::

    uavthreat compare --scenario paper --n-uavs 3 --k 1 --episodes 100000 --model latent

The §8 map has a zero-risk detour, so with ``c = 0`` every strategy reaches P = 1; the default
``--c 0.1`` (Eq. 7, as for Figure 6.9 in the demo) makes the routes short and risky, where
the strategies differ. ``--scenario barrier`` has no risk-free route at any ``c``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from planners.path import NoPathError, Path
from planners.strategies import STRATEGIES, team_paths
from uavthreat_env.evaluation import MissionReport, exact_report, monte_carlo
from uavthreat_env.scenario import Scenario

from .cli_common import (
    add_scenario_arguments,
    markdown_table,
    non_negative_float,
    positive_int,
    prepare_out_dir,
    scenario_from_args,
    write_csv,
    write_json,
)

__all__ = [
    "StrategyResult",
    "compare_strategies",
    "result_rows",
    "plot_comparison",
    "compare_demo_step",
    "add_parser",
    "run",
]

DEFAULT_C = 0.1  # Eq. 7 per-move constant of the comparison (see the module docstring)


@dataclass(frozen=True, eq=False)
class StrategyResult:
    """One strategy's paths and evaluations (``monte_carlo`` is None when not run)."""

    strategy: str
    paths: list[Path] | None
    exact: MissionReport | None
    monte_carlo: MissionReport | None
    plan_seconds: float
    error: str = ""  # why the strategy has no paths (e.g. too few disjoint paths)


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
) -> list[StrategyResult]:
    """Plan and evaluate every strategy on ``scenario``; ``episodes = 0`` skips Monte Carlo.

    A strategy that has no paths (``disjoint`` with too few disjoint routes) is kept with
    its ``error`` message instead of failing the comparison. Monte Carlo of every strategy
    uses the same ``seed``.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r} is not a Scenario.")
    for s in strategies:
        if s not in STRATEGIES:
            raise ValueError(f"strategy {s!r} is unknown: use some of {STRATEGIES}.")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 0:
        raise ValueError(f"episodes={episodes!r} must be an int >= 0 (0 = exact evaluation only).")
    out = []
    for strategy in strategies:
        t0 = time.perf_counter()
        try:
            paths = team_paths(
                scenario.risk, scenario.origin, scenario.target, n_uavs, strategy, c=c, k=k
            )
        except NoPathError as exc:
            out.append(
                StrategyResult(strategy, None, None, None, time.perf_counter() - t0, str(exc))
            )
            continue
        dt = time.perf_counter() - t0
        exact = exact_report(scenario.risk, paths)
        mc = (
            monte_carlo(scenario, paths, episodes, seed=seed, progress=progress)
            if episodes
            else None
        )
        out.append(StrategyResult(strategy, paths, exact, mc, dt))
    return out


def result_rows(results: list[StrategyResult], k: int) -> list[dict]:
    """Table rows: exact and Monte Carlo P(all), P(>= 1), P(>= k) with 95% Wilson intervals."""
    rows = []
    for r in results:
        row: dict = {"strategy": r.strategy}
        if r.exact is None:
            row["note"] = "no paths: " + r.error.split(":")[0]
            rows.append(row)
            continue
        m = r.exact.n_uavs
        columns = [("P(all)", m), ("P(>=1)", 1)] + ([(f"P(>={k})", k)] if 1 < k < m else [])
        for label, kk in columns:  # P(>=k) is P(>=1) for k = 1 and P(all) for k = m
            row[f"{label} exact"] = r.exact.p_at_least(kk)
            if r.monte_carlo is not None:
                lo, hi = r.monte_carlo.interval(kk)
                row[f"{label} MC"] = r.monte_carlo.p_at_least(kk)
                row[f"{label} 95% CI"] = f"[{lo:.4f}, {hi:.4f}]"
        row["P(none) exact"] = r.exact.p_none
        row["mean moves"] = float(np.mean([p.n_moves for p in r.paths]))
        row["shared cells"] = _shared_cells(r.paths)
        row["plan s"] = round(r.plan_seconds, 3)
        rows.append(row)
    return rows


def _shared_cells(paths: list[Path]) -> int:
    """Cells (origin and target excepted) entered by more than one UAV."""
    inner = [np.unique(p.cells[1:-1]) for p in paths]
    cells, counts = np.unique(np.concatenate(inner), return_counts=True)
    return int((counts > 1).sum())


def plot_comparison(
    scenario: Scenario, results: list[StrategyResult], k: int, out=None, title: str | None = None
):
    """The map with every strategy's paths (left) and the outcome distributions (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .figures import COLORS, _draw_map, save_figure

    ok = [r for r in results if r.paths is not None]
    fig = Figure(figsize=(12.5, 5.5))
    FigureCanvasAgg(fig)
    ax_map, ax_bar = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.1]})
    grid = scenario.grid
    mappable = _draw_map(ax_map, grid, scenario.risk.p_kill)
    fig.colorbar(mappable, ax=ax_map, fraction=0.046, pad=0.02, label="P(S)")
    styles = ("-", "--", ":", "-.")
    jitter = 0.12 * float(np.min(grid.step_lengths))  # [m] so that shared paths stay visible
    for i, r in enumerate(ok):
        colour = COLORS[i % len(COLORS)]
        offset = (i - (len(ok) - 1) / 2.0) * jitter
        for u, p in enumerate(r.paths):
            xy = grid.centers[p.cells] + offset
            ax_map.plot(
                xy[:, 0],
                xy[:, 1],
                styles[u % len(styles)],
                color=colour,
                lw=1.4,
                label=r.strategy if u == 0 else None,
            )
    o, t = grid.centers[scenario.origin_cell], grid.centers[scenario.target_cell]
    ax_map.plot(*o, "o", color="black", ms=6)
    ax_map.plot(*t, "*", color="black", ms=12)
    ax_map.legend(loc="lower right", fontsize=8, framealpha=0.85)
    ax_map.set_title("paths (line style = UAV)")
    m = ok[0].exact.n_uavs if ok else 0
    width = 0.8 / max(len(ok), 1)
    j = np.arange(m + 1)
    for i, r in enumerate(ok):
        rep = r.monte_carlo or r.exact
        x = j - 0.4 + width * (i + 0.5)
        yerr = None
        if r.monte_carlo is not None:
            # 95% interval of each P(exactly j) from its own count (Wilson)
            from uavthreat_env.evaluation import wilson_interval

            ci = np.array([wilson_interval(int(c), rep.episodes) for c in rep.counts])
            yerr = np.abs(ci.T - rep.distribution)
        ax_bar.bar(
            x,
            rep.distribution,
            width,
            yerr=yerr,
            color=COLORS[i % len(COLORS)],
            label=r.strategy,
            capsize=2,
        )
        ax_bar.plot(x, r.exact.distribution, "k_", ms=8)
    ax_bar.set_xticks(j)
    ax_bar.set_xlabel("UAVs that arrive")
    ax_bar.set_ylabel("probability (bars: Monte Carlo, black ticks: exact)")
    ax_bar.set_title(f"outcome distribution (mission: at least {k} of {m})")
    ax_bar.legend(fontsize=8)
    fig.suptitle(title or f"{scenario.name}: {m} UAVs, model {scenario.risk.model}")
    fig.tight_layout()
    if out is not None:
        save_figure(fig, out)
    return fig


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
            }
            for r in results
        ],
    }
    write_json(out_dir / "compare.json", data)
    plot_comparison(scenario, results, k, out=out_dir / "compare.png")
    return ["compare.csv", "compare.json", "compare.png"]


# --------------------------------------------------------------------------- demo step
def compare_demo_step(out_dir: FilePath, seed: int = 0) -> list:
    """Demo step: the strategy comparison on the §8 map (3 UAVs, k = 1, latent, 20,000 episodes)."""
    from uavthreat_env.scenarios import paper_section8

    from .demo import DemoSection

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


# ------------------------------------------------------------------------------ CLI
def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "compare",
        help="compare team routing strategies: exact and Monte Carlo P(at least k of m arrive)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_arguments(p)
    p.add_argument("--n-uavs", type=positive_int, default=3, help="team size m (default 3)")
    p.add_argument(
        "--k", type=positive_int, default=1, help="mission success: at least k arrive (default 1)"
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=100000,
        help="Monte Carlo episodes per strategy, 0 = exact only (default 100000)",
    )
    p.add_argument(
        "--model",
        choices=("latent", "independent"),
        default=None,
        help="risk model of the scenario (default: the scenario's)",
    )
    p.add_argument(
        "--c",
        type=non_negative_float,
        default=DEFAULT_C,
        help=f"Eq. 7 per-move constant (default {DEFAULT_C})",
    )
    p.add_argument(
        "--strategies",
        nargs="+",
        choices=STRATEGIES,
        default=list(STRATEGIES),
        metavar="S",
        help=f"subset of {', '.join(STRATEGIES)}",
    )
    p.add_argument(
        "--mc-seed", type=int, default=None, help="Monte Carlo seed (default: --seed, else 0)"
    )
    p.add_argument(
        "--out",
        default="runs/compare",
        metavar="DIR",
        help="output directory (default runs/compare)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    if args.episodes < 0:
        raise ValueError(f"--episodes {args.episodes} must be >= 0 (0 = exact evaluation only).")
    if args.k > args.n_uavs:
        raise ValueError(f"--k {args.k} exceeds --n-uavs {args.n_uavs}: give k <= n_uavs.")
    if args.model is not None:
        args.scenario_params = [*args.scenario_params, ("model", args.model)]
    scenario = scenario_from_args(args)
    mc_seed = (
        args.mc_seed if args.mc_seed is not None else (args.seed if args.seed is not None else 0)
    )
    if mc_seed < 0:
        raise ValueError(f"--mc-seed {mc_seed} must be >= 0.")
    out_dir = prepare_out_dir(args.out)
    t0 = time.perf_counter()
    results = compare_strategies(
        scenario,
        args.n_uavs,
        args.k,
        args.episodes,
        seed=mc_seed,
        c=args.c,
        strategies=args.strategies,
        progress=False if args.no_progress else None,
    )
    meta = {
        "scenario": args.scenario,
        "scenario_params": dict(args.scenario_params),
        "model": scenario.risk.model,
        "n_uavs": args.n_uavs,
        "k": args.k,
        "c": args.c,
        "episodes": args.episodes,
        "mc_seed": mc_seed,
        "interval": "wilson 95%",
    }
    files = write_outputs(out_dir, scenario, results, args.k, meta)
    print(
        f"## {scenario.name}: {args.n_uavs} UAVs, at least {args.k} must arrive, model {scenario.risk.model}, "
        f"c = {args.c:g}, {args.episodes} Monte Carlo episodes per strategy\n"
    )
    print(markdown_table(result_rows(results, args.k)) + "\n")
    for r in results:
        if r.error:
            print(f"{r.strategy}: {r.error}")
    print(f"wrote {', '.join(files)} to {out_dir} in {time.perf_counter() - t0:.1f} s")
    return 0
