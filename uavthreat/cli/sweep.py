"""``uavthreat sweep``: a grid of mission evaluations run as Ray tasks (paper §7, §9).

A sweep is the product of scenarios (registered names with generator seeds, or ``.npz``
files), routing strategies (:mod:`planners.team.strategies`), team sizes m, mission thresholds k,
risk models and Monte Carlo episode counts. Each combination is one **cell**, evaluated by
:func:`uavthreat.experiments.sweeps.run_cell` with the evaluation of ``uavthreat compare``
(:func:`uavthreat.experiments.strategy_eval.evaluate_strategy`): the team's paths by
:func:`planners.team.strategies.team_paths`, then :func:`uavthreat_env.evaluation.exact_report`
where it applies (a static map: no events, no moving threats, no patrols; the joint state
space within ``MAX_EXACT_STATES``) and :func:`uavthreat_env.evaluation.monte_carlo` (95%
Wilson intervals).

Execution. By default every cell is a Ray task (``ray.init()``: a new local Ray instance,
or ``--address auto`` / ``--address HOST:PORT`` to join a running cluster); ``--local`` runs
the cells in this process (``--workers N``: N local processes) and needs no Ray. Ray
schedules and retries (``--retries``, application errors included); the sweep
(:func:`uavthreat.experiments.sweeps.run_sweep`) only submits the cells and collects their results as they
complete. Every cell's Monte Carlo
seed is derived from the config's ``seed`` and the cell itself (not from the order or the
machine it runs on), so the same config gives the same table with Ray and with ``--local``.

Outputs, in ``--out``:

``cells.jsonl``
    One JSON record per finished cell, appended (one ``write`` and an ``fsync`` per line)
    as the cell arrives. A sweep that is interrupted and started again reads it and runs
    only the cells that are missing, so nothing already computed is lost or recomputed.
``sweep.csv``
    The table, one row per cell in grid order (identical for Ray and ``--local``).
``sweep.png``
    P(>= k) by strategy across maps with 95% intervals, one panel per (model, m, k).
``failures.json``
    Cells that still failed after their retries, with the error; they appear in the table
    with status ``failed`` and are tried again by the next run. The exit code is then 1.

Config (YAML, read with PyYAML from the ``ray`` extra; a ``.json`` file needs nothing)::

    # sweep.yaml
    scenarios:                      # names, or mappings with seeds and factory params
      - {name: random-areas, seeds: [0, 1, 2, 3], params: {rows: 30, cols: 30}}
      - {name: paper, seeds: [0]}
      - tiny                        # a scenario without a generator seed
    strategies: [same, sequential-penalty, disjoint]   # default: all
    n_uavs: [2, 3]
    k: [1, 2]                       # combinations with k > n_uavs are left out
    models: [latent, independent]   # default: [latent]
    episodes: 100000                # Monte Carlo episodes per cell (0 = exact only)
    c: 0.1                          # Eq. 7 per-move constant (default 0.1, as compare)
    seed: 0                         # base of every cell's Monte Carlo seed
    retries: 2                      # attempts after the first, per cell
    chunk_size: 4096                # Monte Carlo episodes simulated together (or --chunk-size)

A config that expands to no cells (every k larger than every n_uavs) is refused, as are bad
keys and values, a file that is not UTF-8 or is nested too deeply, and scenario params that
the scenario refuses (one map of each entry is built before the sweep starts). A corrupt
record in ``cells.jsonl`` (not a JSON object with a ``cell_id``, or fields that do not match
its cell) is refused with the line or cell to delete; only a torn last line, which a crash
leaves, is dropped and recomputed.

With ``--local --workers N`` a worker process that dies (killed, out of memory) does not end
the sweep: it is one progress line, the pool is rebuilt and the cells it was running are tried
again (one at a time, so that the one that kills its worker is found and counted as a failed
attempt); the workers end with the sweep's process, even when it is killed with SIGKILL, and
take SIGINT (Ctrl-C) as a kill, without a traceback. Every scenario file (``.npz``) of the
config is loaded before any cell runs: one that is missing, does not load or has another risk
model than ``models`` is refused, naming it. With Ray, ``--address
HOST:PORT`` where nothing listens is refused at once, and a cluster that does not answer
within ``--connect-timeout`` seconds (default 30) ends the command with an error.

Examples::

    uavthreat sweep --config sweep.yaml --local               # this process, no Ray
    uavthreat sweep --config sweep.yaml --local --workers 2   # two local processes
    uavthreat sweep --config sweep.yaml                       # a new local Ray instance
    uavthreat sweep --config sweep.yaml --address auto        # the cluster of `ray start`

On a cluster: install the project with its ``ray`` extra on every node
(``pip install -c constraints.txt -e ".[ray]"``), ``ray start --head`` on one node and
``ray start --address HEAD:6379`` on the others, then run the command on the head node with
``--address auto``. Running it again with the same ``--out`` resumes the sweep.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

from uavthreat.cli.args import add_out_argument, positive_float, positive_int
from uavthreat.experiments.sweeps import FAILURES, load_config, run_sweep, table_rows
from uavthreat.experiments.sweeps.runners import DEFAULT_CONNECT_TIMEOUT
from uavthreat.experiments.tables import markdown_table

__all__ = ["add_arguments", "run"]

HELP = "run a grid of strategy evaluations (maps x strategies x m x k x models) on Ray"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, metavar="SWEEP.yaml", help="the sweep config")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--address",
        default=None,
        metavar="auto|HOST:PORT",
        help="join a running Ray cluster (default: start a local Ray instance)",
    )
    where.add_argument(
        "--local", action="store_true", help="run in this process (or --workers processes), no Ray"
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="--local: number of processes (default 1); local Ray instance: its CPUs (default all)",
    )
    p.add_argument(
        "--retries",
        type=int,
        default=None,
        help="attempts after the first per cell (default: config, else 2)",
    )
    p.add_argument(
        "--chunk-size",
        type=positive_int,
        default=None,
        metavar="N",
        help="Monte Carlo episodes simulated together, memory grows with N (default: config "
        "key chunk_size, else the evaluation's); part of each cell's identity",
    )
    p.add_argument(
        "--connect-timeout",
        type=positive_float,
        default=DEFAULT_CONNECT_TIMEOUT,
        metavar="SECONDS",
        help=f"Ray: seconds to wait for the cluster to answer (default {DEFAULT_CONNECT_TIMEOUT:g})",
    )
    add_out_argument(p, "runs/sweep")
    p.add_argument("--no-figure", action="store_true", help="do not draw sweep.png")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    if args.retries is not None:
        if args.retries < 0:
            raise ValueError(f"--retries {args.retries} must be >= 0.")
        config = replace(config, retries=args.retries)
    if args.chunk_size is not None:
        config = replace(config, chunk_size=args.chunk_size)
    if args.address is not None and args.workers is not None:
        raise ValueError(
            "--workers sets the CPUs of a new local Ray instance; with --address the cluster "
            "has its own: drop --workers."
        )

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    result = run_sweep(
        config,
        args.out,
        backend="local" if args.local else "ray",
        address=args.address,
        workers=args.workers,
        progress=None if args.quiet else say,
        figure=not args.no_figure,
        connect_timeout=args.connect_timeout,
    )
    rows = table_rows(result.cells, result.records)
    brief = [{k: v for k, v in r.items() if k not in ("cell_id", "mc_seed", "note")} for r in rows]
    print(markdown_table(brief) + "\n")
    secs = result.seconds
    print(
        f"{len(result.computed)} cells computed, {len(result.reused)} reused, "
        f"{len(result.failures)} failed; {secs:.1f} s "
        f"({len(result.computed) / secs if secs > 0 else 0.0:.2f} cells/s, "
        f"{result.episodes / secs if secs > 0 else 0.0:.0f} episodes/s); "
        f"wrote {', '.join(result.files)} to {args.out}"
    )
    if result.failures:
        for f in result.failures:
            print(
                f"FAILED {f['cell_id']} ({f['scenario']} seed {f['map_seed']} {f['strategy']} "
                f"m={f['n_uavs']} k={f['k']}) after {f['attempts']} attempts: {f['error']}",
                file=sys.stderr,
            )
        print(
            f"uavthreat: {len(result.failures)} cell(s) failed (see {FAILURES}); run the same "
            "command again to retry them.",
            file=sys.stderr,
        )
        return 1
    return 0
