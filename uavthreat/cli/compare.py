"""``uavthreat compare``: routing strategies for m UAVs, exact and Monte Carlo (paper §7, §9).

For each strategy of :mod:`planners.team.strategies` (``same``, ``sequential-penalty``,
``disjoint``, ``optimize``) the team's paths are planned on the scenario, evaluated exactly
(:func:`uavthreat_env.evaluation.exact_outcome`) and flown ``--episodes`` times on the
batched simulator (:func:`uavthreat_env.evaluation.monte_carlo`, 95% Wilson intervals).
Prints a table and writes ``compare.csv``, ``compare.json`` and ``compare.png`` (the map with
every strategy's paths, and a bar chart of the distribution of the number of arrivals) into
``--out``, each atomically.

Example::

    uavthreat compare --scenario paper --n-uavs 3 --k 1 --episodes 100000 --model latent

``--chunk-size N`` sets the episodes simulated together (``chunk_size`` of ``monte_carlo``):
memory grows with N times the map's cells; the same seed and N give the same table. A run
that is killed leaves each output complete or absent (only a hidden ``.NAME.*.tmp`` of the
file being written may remain).

The §8 map has a zero-risk detour, so with ``c = 0`` every strategy reaches P = 1; the default
``--c 0.1`` (Eq. 7, as for Figure 6.9 in the demo) makes the routes short and risky, where
the strategies differ. ``--scenario barrier`` has no risk-free route at any ``c``. On a map
that changes during the flight (``paper-dynamic``, moving threats, patrols) the exact figure
does not apply and is left out: only Monte Carlo compares the strategies there.
"""

from __future__ import annotations

import argparse
import time

from planners.team.strategies import STRATEGIES
from uavthreat.cli.args import (
    add_out_argument,
    add_team_arguments,
    count,
    positive_int,
    scenario_from_args,
)
from uavthreat.experiments.comparison import (
    DEFAULT_C,
    check_strategies,
    compare_strategies,
    result_rows,
    write_outputs,
)
from uavthreat.experiments.strategy_eval import DYNAMIC_MAP_NOTE
from uavthreat.experiments.tables import markdown_table
from uavthreat_env.atomic import prepare_out_dir
from uavthreat_env.exact import MAX_EXACT_STATES, ExactStatesError

__all__ = ["add_arguments", "run"]

HELP = "compare team routing strategies: exact and Monte Carlo P(at least k of m arrive)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_team_arguments(p, 3, DEFAULT_C)
    p.add_argument(
        "--k", type=positive_int, default=1, help="mission success: at least k arrive (default 1)"
    )
    p.add_argument(
        "--episodes",
        type=count,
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
        "--chunk-size",
        type=positive_int,
        default=None,
        metavar="N",
        help="Monte Carlo episodes simulated together: memory grows with N (default: "
        "uavthreat_env.evaluation.monte_carlo's)",
    )
    add_out_argument(p, "runs/compare")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    if args.episodes < 0:
        raise ValueError(f"--episodes {args.episodes} must be >= 0 (0 = exact evaluation only).")
    if args.k > args.n_uavs:
        raise ValueError(f"--k {args.k} exceeds --n-uavs {args.n_uavs}: give k <= n_uavs.")
    if args.model is not None:
        given = dict(args.scenario_params).get("model")
        if given is not None:
            raise ValueError(
                f"--model {args.model} and --set model={given!r} both give the risk model: "
                "give one of them."
            )
        args.scenario_params = [*args.scenario_params, ("model", args.model)]
    scenario = scenario_from_args(args)
    mc_seed = (
        args.mc_seed if args.mc_seed is not None else (args.seed if args.seed is not None else 0)
    )
    if mc_seed < 0:
        raise ValueError(f"--mc-seed {mc_seed} must be >= 0.")
    check_strategies(args.strategies)  # before --out is made: a refused run leaves no directory
    out_dir = prepare_out_dir(args.out, ["compare.csv", "compare.json", "compare.png"])
    t0 = time.perf_counter()
    try:
        results = compare_strategies(
            scenario,
            args.n_uavs,
            args.k,
            args.episodes,
            seed=mc_seed,
            c=args.c,
            strategies=args.strategies,
            progress=False if args.no_progress else None,
            chunk_size=args.chunk_size,
        )
    except ExactStatesError as exc:  # the library's advice names monte_carlo(...), not flags
        raise ValueError(
            f"--n-uavs {args.n_uavs}: the sequential-penalty and optimize strategies choose "
            f"their paths by the exact P(at least k arrive), and {exc.n_uavs} UAVs on "
            f"{exc.n_paths} distinct paths make {exc.n_states} joint states, above "
            f"MAX_EXACT_STATES={MAX_EXACT_STATES}: give a smaller --n-uavs, or --strategies "
            "same disjoint with --episodes N > 0 (Monte Carlo)."
        ) from None
    meta = {
        "scenario": args.scenario,
        "scenario_params": dict(args.scenario_params),
        "model": scenario.risk.model,
        "n_uavs": args.n_uavs,
        "k": args.k,
        "c": args.c,
        "episodes": args.episodes,
        "mc_seed": mc_seed,
        "chunk_size": args.chunk_size,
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
        elif r.exact is None and r.monte_carlo is None:
            # a map that changes in flight has no exact figure at any team size
            other = "" if r.note == DYNAMIC_MAP_NOTE else ", or a smaller --n-uavs"
            print(
                f"{r.strategy}: no figure ({r.note}): give --episodes N > 0 for Monte Carlo{other}."
            )
    print(f"wrote {', '.join(files)} to {out_dir} in {time.perf_counter() - t0:.1f} s")
    return 0
