"""``uavthreat sweep``: a grid of mission evaluations run as Ray tasks (issue 8; paper §7, §9).

A sweep is the product of scenarios (registered names with generator seeds, or ``.npz``
files), routing strategies (:mod:`planners.strategies`), team sizes m, mission thresholds k,
risk models and Monte Carlo episode counts. Each combination is one **cell**, evaluated by
:func:`run_cell` with the existing evaluation: the team's paths by
:func:`planners.strategies.team_paths`, then :func:`uavthreat_env.evaluation.exact_report`
where it applies (a static map: no events, no moving threats, no patrols; the joint state
space within ``MAX_EXACT_STATES``) and :func:`uavthreat_env.evaluation.monte_carlo` (95%
Wilson intervals).

Execution. By default every cell is a Ray task (``ray.init()``: a new local Ray instance,
or ``--address auto`` / ``--address HOST:PORT`` to join a running cluster); ``--local`` runs
the cells in this process (``--workers N``: N local processes) and needs no Ray. Ray
schedules and retries (``--retries``, application errors included); this module only
submits the cells and collects their results as they complete. Every cell's Monte Carlo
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
import hashlib
import itertools
import json
import math
import os
import socket
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from uavthreat_env.atomic import write_text_atomic
from uavthreat_env.evaluation import DEFAULT_CHUNK

from .cli_common import markdown_table, positive_int, prepare_out_dir, write_csv, write_json

__all__ = [
    "SweepConfig",
    "SweepCell",
    "SweepResult",
    "load_config",
    "parse_config",
    "expand_cells",
    "run_cell",
    "run_sweep",
    "read_records",
    "append_record",
    "table_rows",
    "plot_sweep",
    "add_parser",
    "run",
]

DEFAULT_C = 0.1  # Eq. 7 per-move constant, the default of ``uavthreat compare``
RECORDS = "cells.jsonl"
TABLE = "sweep.csv"
FIGURE = "sweep.png"
FAILURES = "failures.json"
_CONFIG_KEYS = (
    "scenarios",
    "strategies",
    "n_uavs",
    "k",
    "models",
    "episodes",
    "c",
    "seed",
    "chunk_size",
    "retries",
)
_DONE = ("ok", "no-paths")  # statuses of finished cells (a cell without paths is a result)


class SweepConfigError(ValueError):
    """A bad sweep config: the message names the key, the bad value and what to give instead."""


# ----------------------------------------------------------------------------- config
@dataclass(frozen=True)
class ScenarioSpec:
    """One entry of ``scenarios``: a registered name (or ``.npz`` file), its seeds and params."""

    name: str
    seeds: tuple[int | None, ...] = (None,)  # None: the factory's default (or a file)
    params: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class SweepConfig:
    """A parsed sweep config (see the module docstring for the file format)."""

    scenarios: tuple[ScenarioSpec, ...]
    strategies: tuple[str, ...]
    n_uavs: tuple[int, ...]
    k: tuple[int, ...]
    models: tuple[str, ...] = ("latent",)
    episodes: tuple[int, ...] = (10000,)
    c: float = DEFAULT_C
    seed: int = 0
    chunk_size: int = DEFAULT_CHUNK  # Monte Carlo episodes per batch (evaluation's default)
    retries: int = 2


def _as_list(key: str, value: Any) -> list:
    if isinstance(value, (list, tuple)):
        if not value:
            raise SweepConfigError(f"config key {key!r} is an empty list: give at least one value.")
        return list(value)
    return [value]


def _ints(key: str, value: Any, low: int) -> tuple[int, ...]:
    out = []
    for v in _as_list(key, value):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise SweepConfigError(
                f"config key {key!r} has {v!r}: give an int >= {low} or a list of them."
            )
        out.append(int(v))
    return tuple(dict.fromkeys(out))  # keep the order, drop repeats


def _scenario_spec(k: int, entry: Any) -> ScenarioSpec:
    from uavthreat_env.scenarios import scenario_names

    if isinstance(entry, str):
        entry = {"name": entry}
    if not isinstance(entry, Mapping):
        raise SweepConfigError(
            f"scenarios[{k}]={entry!r} is not a name or a mapping: give e.g. 'paper' or "
            "{name: random-areas, seeds: [0, 1], params: {rows: 30}}."
        )
    unknown = sorted(set(entry) - {"name", "seeds", "params"})
    if unknown:
        raise SweepConfigError(
            f"scenarios[{k}] has unknown key(s) {unknown}: use name, seeds and params."
        )
    name = entry.get("name")
    if not isinstance(name, str) or not (name.endswith(".npz") or name in scenario_names()):
        raise SweepConfigError(
            f"scenarios[{k}] has name={name!r}: give one of {scenario_names()} or a .npz file."
        )
    seeds_raw = entry.get("seeds")
    seeds: tuple[int | None, ...] = (
        (None,) if seeds_raw is None else _ints(f"scenarios[{k}].seeds", seeds_raw, 0)
    )
    params = entry.get("params") or {}
    if not isinstance(params, Mapping) or not all(isinstance(p, str) for p in params):
        raise SweepConfigError(
            f"scenarios[{k}].params={params!r} is not a mapping of parameter names to values."
        )
    for reserved in ("seed", "model", "n_uavs"):
        if reserved in params:
            raise SweepConfigError(
                f"scenarios[{k}].params has {reserved!r}: give it as "
                f"{'seeds' if reserved == 'seed' else reserved + 's' if reserved == 'model' else 'n_uavs'} "
                "of the sweep instead."
            )
    if name.endswith(".npz") and (seeds != (None,) or params):
        raise SweepConfigError(
            f"scenarios[{k}] is the file {name!r}: a file takes no seeds or params."
        )
    return ScenarioSpec(name, seeds, tuple(sorted(params.items())))


def parse_config(data: Any) -> SweepConfig:
    """Validate a config mapping (as read from YAML or JSON) into a :class:`SweepConfig`."""
    from planners.strategies import STRATEGIES
    from uavthreat_env.risk import RISK_MODELS

    if not isinstance(data, Mapping):
        raise SweepConfigError(
            f"the config is {type(data).__name__}, not a mapping: give keys such as "
            "scenarios, strategies, n_uavs, k, episodes."
        )
    data = dict(data)
    if "model" in data and "models" not in data:
        data["models"] = data.pop("model")
    unknown = sorted(set(data) - set(_CONFIG_KEYS))
    if unknown:
        raise SweepConfigError(f"config has unknown key(s) {unknown}: use some of {_CONFIG_KEYS}.")
    if "scenarios" not in data:
        raise SweepConfigError("config has no 'scenarios': give a list of scenario names.")
    scenarios = tuple(
        _scenario_spec(i, e) for i, e in enumerate(_as_list("scenarios", data["scenarios"]))
    )
    strategies = tuple(_as_list("strategies", data.get("strategies", list(STRATEGIES))))
    for s in strategies:
        if s not in STRATEGIES:
            raise SweepConfigError(
                f"config key 'strategies' has {s!r}: use some of {list(STRATEGIES)}."
            )
    models = tuple(_as_list("models", data.get("models", ["latent"])))
    for m in models:
        if m not in RISK_MODELS:
            raise SweepConfigError(
                f"config key 'models' has {m!r}: use some of {list(RISK_MODELS)}."
            )
    c = data.get("c", DEFAULT_C)
    if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) or c < 0:
        raise SweepConfigError(f"config key 'c' is {c!r}: give a finite number >= 0 (Eq. 7).")
    seed = _ints("seed", data.get("seed", 0), 0)
    chunk = _ints("chunk_size", data.get("chunk_size", DEFAULT_CHUNK), 1)
    retries = _ints("retries", data.get("retries", 2), 0)
    for key, val in (("seed", seed), ("chunk_size", chunk), ("retries", retries)):
        if len(val) != 1:
            raise SweepConfigError(f"config key {key!r} is a list: give one int.")
    return SweepConfig(
        scenarios=scenarios,
        strategies=tuple(dict.fromkeys(strategies)),
        n_uavs=_ints("n_uavs", data.get("n_uavs", 3), 1),
        k=_ints("k", data.get("k", 1), 1),
        models=tuple(dict.fromkeys(models)),
        episodes=_ints("episodes", data.get("episodes", 10000), 0),
        c=float(c),
        seed=seed[0],
        chunk_size=chunk[0],
        retries=retries[0],
    )


def load_config(path: str | os.PathLike) -> SweepConfig:
    """Read a sweep config file: YAML (needs PyYAML) or, for ``*.json``, JSON."""
    path = FilePath(path)
    if not path.is_file():
        raise SweepConfigError(f"--config {os.fspath(path)!r} is not a file: give a SWEEP.yaml.")
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SweepConfigError(
                f"--config {os.fspath(path)!r} is not valid JSON: {exc}."
            ) from None
        return parse_config(data)
    try:
        import yaml
    except ImportError:
        raise SweepConfigError(
            f"--config {os.fspath(path)!r} is YAML, and reading YAML needs PyYAML, which is not "
            "installed: pip install 'uavthreat[ray]' (or pyyaml), or give the config as .json."
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SweepConfigError(f"--config {os.fspath(path)!r} is not valid YAML: {exc}") from None
    return parse_config(data)


# ------------------------------------------------------------------------------ cells
@dataclass(frozen=True)
class SweepCell:
    """One evaluation of the grid: a map, a strategy, a team size, a mission and a budget.

    ``mc_seed`` is derived from the config's seed and the cell's map, model, m and episodes
    (not its strategy), so the strategies of one map share their Monte Carlo stream as in
    ``uavthreat compare``.
    """

    scenario: str
    map_seed: int | None
    params: tuple[tuple[str, Any], ...]
    strategy: str
    n_uavs: int
    k: int
    model: str
    episodes: int
    c: float
    mc_seed: int
    chunk_size: int
    index: int = field(default=0, compare=False)  # position in the grid (table order)

    def spec(self) -> dict[str, Any]:
        """The fields that define the result (JSON-ready, without ``index``)."""
        d = asdict(self)
        d.pop("index")
        d["params"] = {k: v for k, v in self.params}
        return d

    @property
    def cell_id(self) -> str:
        """A content hash of :meth:`spec`: the same cell has the same id in every run."""
        key = json.dumps(self.spec(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(key.encode()).hexdigest()[:16]

    @property
    def map_label(self) -> str:
        """``name`` or ``name:seed``, and the params when there are any."""
        label = self.scenario if self.map_seed is None else f"{self.scenario}:{self.map_seed}"
        if self.params:
            label += "(" + ",".join(f"{k}={v}" for k, v in self.params) + ")"
        return label


def _derive_seed(*parts: Any) -> int:
    # A stable 63-bit seed from the cell's identity (sha256, not hash(): hash() is salted per process).
    key = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little") >> 1


def expand_cells(config: SweepConfig) -> list[SweepCell]:
    """Every cell of the grid in table order; combinations with k > n_uavs are left out.

    Order: scenario entry, map seed, then model, m, k, episodes and strategy (the strategies
    of one map side by side).
    """
    cells = []
    for spec in config.scenarios:
        params_json = {k_: v for k_, v in spec.params}
        for map_seed in spec.seeds:
            for model, m, k, episodes, strategy in itertools.product(
                config.models, config.n_uavs, config.k, config.episodes, config.strategies
            ):
                if k > m:
                    continue
                mc_seed = _derive_seed(
                    config.seed, spec.name, map_seed, params_json, model, m, episodes
                )
                cells.append(
                    SweepCell(
                        spec.name,
                        map_seed,
                        spec.params,
                        strategy,
                        m,
                        k,
                        model,
                        episodes,
                        config.c,
                        mc_seed,
                        config.chunk_size,
                        index=len(cells),
                    )
                )
    ids = [c.cell_id for c in cells]
    if len(set(ids)) != len(ids):
        raise SweepConfigError(
            "the config lists the same cell twice (a scenario entry repeated): remove the repeat."
        )
    return cells


def build_cell_scenario(cell: SweepCell):
    """The cell's :class:`Scenario` (its factory with ``seed``, ``model`` and its params)."""
    from uavthreat_env.scenarios import make_scenario

    if cell.scenario.endswith(".npz"):
        sc = make_scenario(cell.scenario)
        if sc.risk.model != cell.model:
            raise ValueError(
                f"scenario file {cell.scenario!r} has model {sc.risk.model!r}, not "
                f"{cell.model!r}: list only its model in 'models' for this file."
            )
        return sc
    kwargs = dict(cell.params)
    kwargs["model"] = cell.model
    if cell.map_seed is not None:
        kwargs["seed"] = cell.map_seed
    return make_scenario(cell.scenario, **kwargs)


def _exact_applies(sc) -> bool:
    # exact_outcome assumes one static map for the whole flight (§7): no scripted map
    # changes, no moving threats, no patrols.
    return not sc.events and sc.threat_speed == 0.0 and not sc.patrols


def run_cell(cell: SweepCell) -> dict[str, Any]:
    """Evaluate one cell: plan the team's paths, exact where it applies, then Monte Carlo.

    Returns a JSON-ready record: the cell's spec and id, ``status`` (``"ok"``, or
    ``"no-paths"`` when the strategy has no paths, e.g. too few disjoint routes: a result,
    not a failure), the exact and Monte Carlo evaluations and the wall time. Any other error
    propagates, so that the runner retries the cell and reports it.
    """
    from planners.path import NoPathError
    from planners.strategies import team_paths
    from uavthreat_env.evaluation import EvaluationError, exact_report, monte_carlo

    t0 = time.perf_counter()
    sc = build_cell_scenario(cell)
    record: dict[str, Any] = {
        "cell_id": cell.cell_id,
        "index": cell.index,
        **cell.spec(),
        "status": "ok",
        "note": "",
        "exact": None,
        "monte_carlo": None,
    }
    try:
        paths = team_paths(
            sc.risk, sc.origin, sc.target, cell.n_uavs, cell.strategy, c=cell.c, k=cell.k
        )
    except NoPathError as exc:
        record.update(status="no-paths", note=str(exc))
        record.update(seconds=time.perf_counter() - t0, worker=_worker())
        return record
    inner = [np.unique(p.cells[1:-1]) for p in paths]
    _, counts = np.unique(np.concatenate(inner), return_counts=True)
    record["mean_moves"] = float(np.mean([p.n_moves for p in paths]))
    record["shared_cells"] = int((counts > 1).sum())
    record["paths"] = [p.cells.tolist() for p in paths]
    if _exact_applies(sc):
        try:
            record["exact"] = exact_report(sc.risk, paths).to_dict()
        except EvaluationError as exc:  # too many joint states: Monte Carlo only
            record["note"] = f"exact skipped: {exc}"
    else:
        record["note"] = "exact skipped: the scenario's map changes during the flight"
    if cell.episodes > 0:
        mc = monte_carlo(
            sc,
            paths,
            cell.episodes,
            seed=cell.mc_seed,
            chunk_size=cell.chunk_size,
            progress=False,
        )
        record["monte_carlo"] = mc.to_dict()
    record.update(seconds=time.perf_counter() - t0, worker=_worker())
    return record


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


# ----------------------------------------------------------------------- records file
def read_records(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The finished cells of a ``cells.jsonl`` file, by cell id (the last record wins).

    A last line cut short by a crash (no newline, or not JSON) is dropped and the file is
    rewritten without it (atomically), so that the next append starts on a fresh line.
    """
    path = FilePath(path)
    if not path.exists():
        return {}
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    records: dict[str, dict[str, Any]] = {}
    good: list[bytes] = []
    bad = 0
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            cell_id = rec["cell_id"]
        except (json.JSONDecodeError, KeyError, TypeError):
            if i == len(lines) - 1 and not tail:
                bad += 1  # a torn last line is expected after a crash; drop it
                continue
            raise ValueError(
                f"{os.fspath(path)} line {i + 1} is not a cell record: delete the file (or "
                "that line) to recompute, or give another --out."
            ) from None
        records[cell_id] = rec
        good.append(line)
    if tail or bad:
        write_text_atomic(path, b"".join(g + b"\n" for g in good).decode())
    return records


def append_record(path: str | os.PathLike, record: Mapping[str, Any]) -> None:
    """Append one record as a line: one ``write`` of the whole line, then ``fsync``."""
    data = (json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n").encode()
    fd = os.open(os.fspath(path), os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        view = memoryview(data)
        while view:  # os.write may write less than asked (rare on local files)
            n = os.write(fd, view)
            view = view[n:]
        os.fsync(fd)
    finally:
        os.close(fd)


# ------------------------------------------------------------------------- execution
@dataclass
class SweepResult:
    """What :func:`run_sweep` did: every cell's record (grid order), the failures, timings."""

    cells: list[SweepCell]
    records: dict[str, dict[str, Any]]
    failures: list[dict[str, Any]]
    computed: list[str]  # ids of the cells computed by this run (not read back from the file)
    reused: list[str]  # ids of the cells found finished in cells.jsonl
    seconds: float
    files: list[str] = field(default_factory=list)

    @property
    def episodes(self) -> int:
        """Monte Carlo episodes run by this run."""
        by_id = {c.cell_id: c for c in self.cells}
        return sum(by_id[i].episodes for i in self.computed if self.records[i]["status"] == "ok")


def _failure(cell: SweepCell, exc: BaseException, attempts: int) -> dict[str, Any]:
    cause = getattr(exc, "cause", None)  # RayTaskError wraps the task's exception
    err = cause if isinstance(cause, BaseException) else exc
    return {
        "cell_id": cell.cell_id,
        "index": cell.index,
        **cell.spec(),
        "status": "failed",
        "attempts": attempts,
        "error": f"{type(err).__name__}: {err}",
        "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))[-4000:],
    }


def _run_local(cells, task, retries, workers, on_done, on_fail) -> None:
    if workers <= 1:
        for cell in cells:
            for attempt in range(1, retries + 2):
                try:
                    rec = task(cell)
                except Exception as exc:
                    if attempt > retries:
                        on_fail(cell, exc, attempt)
                else:
                    on_done(cell, rec)
                    break
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # spawn, not fork: a forked child would inherit the parent's threads (numba, tqdm) mid-state.
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = {pool.submit(task, cell): (cell, 1) for cell in cells}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    cell, attempt = pending.pop(fut)
                    try:
                        rec = fut.result()
                    except Exception as exc:
                        if attempt > retries:
                            on_fail(cell, exc, attempt)
                        else:
                            pending[pool.submit(task, cell)] = (cell, attempt + 1)
                    else:
                        on_done(cell, rec)
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise


def _run_ray(cells, task, retries, address, num_cpus, on_done, on_fail) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError(
            "Ray is not installed: pip install -c constraints.txt -e '.[ray]' (or use the "
            ".venv-ray of `make test-ray`), or run the sweep with --local."
        ) from None
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": "WARNING"}
        if address is not None:
            kwargs["address"] = address
        elif num_cpus is not None:
            kwargs["num_cpus"] = num_cpus
        ray.init(**kwargs)
        started = True
    try:
        # Ray retries a task whose worker died or that raised (retry_exceptions).
        remote = ray.remote(max_retries=retries, retry_exceptions=True, num_cpus=1)(_call_task)
        task_ref = ray.put(task)  # shipped once; any picklable callable (partials included)
        pending = {remote.remote(task_ref, cell): cell for cell in cells}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    cell = pending.pop(ref)
                    try:
                        rec = ray.get(ref)
                    except Exception as exc:  # RayTaskError, WorkerCrashedError, ...
                        on_fail(cell, exc, retries + 1)
                    else:
                        on_done(cell, rec)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()


def _call_task(task: Callable[[SweepCell], dict[str, Any]], cell: SweepCell) -> dict[str, Any]:
    # The Ray task: ray.remote takes functions only, not partials or other callables.
    return task(cell)


def run_sweep(
    config: SweepConfig,
    out_dir: str | os.PathLike,
    *,
    backend: str = "ray",
    address: str | None = None,
    workers: int | None = None,
    task: Callable[[SweepCell], dict[str, Any]] | None = None,
    progress: Callable[[str], None] | None = None,
    figure: bool = True,
) -> SweepResult:
    """Run every cell of ``config`` that ``out_dir/cells.jsonl`` does not hold yet.

    Parameters
    ----------
    config : SweepConfig
    out_dir : path
        Created if needed; holds ``cells.jsonl``, ``sweep.csv``, ``sweep.png`` and
        ``failures.json`` (see the module docstring).
    backend : {"ray", "local"}
        ``"ray"``: one Ray task per cell (joins ``address``, or uses the Ray instance already
        initialised in this process, or starts one with ``workers`` CPUs); ``"local"``: in
        this process, or in ``workers`` processes.
    task : callable, optional
        The cell evaluator, :func:`run_cell` by default (a hook for other evaluations and
        for tests); it must be picklable for Ray and for ``workers > 1``.
    progress : callable, optional
        Called with one line of text per finished or failed cell.
    figure : bool
        Draw ``sweep.png``.

    Returns
    -------
    SweepResult
        The records of every cell (those of failed cells have ``status = "failed"``).
    """
    if backend not in ("ray", "local"):
        raise ValueError(f"backend={backend!r} is unknown: use 'ray' or 'local'.")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers={workers!r} must be None or an int >= 1.")
    if backend == "local" and address is not None:
        raise ValueError(f"address={address!r} applies to the Ray backend only, not to 'local'.")
    task = task or run_cell
    t0 = time.perf_counter()
    out = prepare_out_dir(out_dir)
    records_path = out / RECORDS
    cells = expand_cells(config)
    stored = read_records(records_path)
    records: dict[str, dict[str, Any]] = {}
    todo = []
    for cell in cells:
        rec = stored.get(cell.cell_id)
        if rec is not None and rec.get("status") in _DONE:
            records[cell.cell_id] = rec
        else:
            todo.append(cell)
    reused = list(records)
    computed: list[str] = []
    failures: list[dict[str, Any]] = []
    say = progress or (lambda line: None)
    total = len(cells)
    say(f"sweep: {total} cells, {len(reused)} already in {records_path}, {len(todo)} to run")

    def on_done(cell: SweepCell, rec: dict[str, Any]) -> None:
        append_record(records_path, rec)  # first on disk, so that an interrupt loses nothing
        records[cell.cell_id] = rec
        computed.append(cell.cell_id)
        say(f"[{len(records)}/{total}] {_describe(cell)}: {_summary(rec)}")

    def on_fail(cell: SweepCell, exc: BaseException, attempts: int) -> None:
        fail = _failure(cell, exc, attempts)
        failures.append(fail)
        records[cell.cell_id] = fail
        say(f"[FAILED after {attempts} attempts] {_describe(cell)}: {fail['error']}")

    try:
        if todo:
            if backend == "local":
                _run_local(todo, task, config.retries, workers or 1, on_done, on_fail)
            else:
                _run_ray(todo, task, config.retries, address, workers, on_done, on_fail)
    finally:
        # Even after an interrupt: the table and failures of what is known so far.
        known = [c for c in cells if c.cell_id in records]
        write_csv(out / TABLE, table_rows(known, records))
        write_json(out / FAILURES, failures)
    files = [RECORDS, TABLE, FAILURES]
    if figure:
        plot_sweep(cells, records, out / FIGURE)
        files.append(FIGURE)
    return SweepResult(cells, records, failures, computed, reused, time.perf_counter() - t0, files)


def _describe(cell: SweepCell) -> str:
    return (
        f"{cell.map_label} {cell.strategy} m={cell.n_uavs} k={cell.k} {cell.model} "
        f"{cell.episodes} ep"
    )


def _summary(rec: Mapping[str, Any]) -> str:
    if rec["status"] != "ok":
        return rec["status"]
    k = str(rec["k"])
    parts = []
    if rec.get("exact"):
        parts.append(f"exact P(>={k}) = {rec['exact']['p_at_least'][k]:.4f}")
    if rec.get("monte_carlo"):
        mc = rec["monte_carlo"]
        lo, hi = mc["interval_95"][k]
        parts.append(f"MC {mc['p_at_least'][k]:.4f} [{lo:.4f}, {hi:.4f}]")
    return ", ".join(parts) + f" ({rec.get('seconds', 0.0):.1f} s)"


# ---------------------------------------------------------------------------- outputs
def table_rows(cells: Iterable[SweepCell], records: Mapping[str, Mapping[str, Any]]) -> list[dict]:
    """One table row per cell: P(>= k), P(all), P(none), exact and Monte Carlo with 95% CI.

    Only deterministic values (no timings, no worker names): the same config gives the same
    table wherever it ran.
    """
    rows = []
    for cell in cells:
        rec = records[cell.cell_id]
        row: dict[str, Any] = {
            "cell_id": cell.cell_id,
            "map": cell.map_label,
            "strategy": cell.strategy,
            "n_uavs": cell.n_uavs,
            "k": cell.k,
            "model": cell.model,
            "episodes": cell.episodes,
            "status": rec["status"],
        }
        k = str(cell.k)
        ex = rec.get("exact")
        mc = rec.get("monte_carlo")
        row["P(>=k) exact"] = ex["p_at_least"][k] if ex else ""
        row["P(>=k) MC"] = mc["p_at_least"][k] if mc else ""
        row["P(>=k) CI low"] = mc["interval_95"][k][0] if mc else ""
        row["P(>=k) CI high"] = mc["interval_95"][k][1] if mc else ""
        row["P(all) exact"] = ex["p_all"] if ex else ""
        row["P(all) MC"] = mc["p_all"] if mc else ""
        row["P(none) exact"] = ex["p_none"] if ex else ""
        row["P(none) MC"] = mc["p_none"] if mc else ""
        row["mean moves"] = rec.get("mean_moves", "")
        row["shared cells"] = rec.get("shared_cells", "")
        row["mc_seed"] = cell.mc_seed
        note = rec.get("error") or rec.get("note") or ""
        row["note"] = note.splitlines()[0][:200] if note else ""
        rows.append(row)
    return rows


def plot_sweep(cells: Sequence[SweepCell], records: Mapping[str, Mapping[str, Any]], out=None):
    """P(>= k) by strategy across maps, with 95% Wilson intervals; one panel per (model, m, k).

    Dots: Monte Carlo with its interval; crosses: exact. Cells without a result (no paths,
    failed, not run yet) leave a gap.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .figures import COLORS, save_figure

    groups: dict[tuple, list[SweepCell]] = {}
    for c in cells:
        groups.setdefault((c.model, c.n_uavs, c.k, c.episodes), []).append(c)
    n = max(len(groups), 1)
    ncols = min(n, 2)
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(6.5 * ncols, 3.8 * nrows))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, ((model, m, k, episodes), group) in zip(axes, groups.items(), strict=False):
        maps = list(dict.fromkeys(c.map_label for c in group))
        strategies = list(dict.fromkeys(c.strategy for c in group))
        width = 0.8 / max(len(strategies), 1)
        for si, strategy in enumerate(strategies):
            colour = COLORS[si % len(COLORS)]
            xs, ys, lo, hi, xe, ye = [], [], [], [], [], []
            for c in group:
                if c.strategy != strategy:
                    continue
                rec = records.get(c.cell_id)
                if rec is None or rec.get("status") != "ok":
                    continue
                x = maps.index(c.map_label) - 0.4 + width * (si + 0.5)
                mc, ex = rec.get("monte_carlo"), rec.get("exact")
                if mc:
                    p = mc["p_at_least"][str(k)]
                    a, b = mc["interval_95"][str(k)]
                    xs.append(x)
                    ys.append(p)
                    lo.append(max(p - a, 0.0))  # rounding may put p a hair outside
                    hi.append(max(b - p, 0.0))
                if ex:
                    xe.append(x)
                    ye.append(ex["p_at_least"][str(k)])
            if xs:
                ax.errorbar(
                    xs, ys, yerr=[lo, hi], fmt="o", ms=4, capsize=2, color=colour, label=strategy
                )
            if xe:
                ax.plot(xe, ye, "x", color=colour, ms=6, label=None if xs else strategy)
        ax.set_xticks(range(len(maps)))
        ax.set_xticklabels(maps, rotation=30, ha="right", fontsize=7)
        ax.set_ylabel(f"P(at least {k} of {m} arrive)")
        ax.set_title(f"{model}, m = {m}, k = {k}, {episodes} episodes", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # empty when no cell of the panel has a result
            ax.legend(fontsize=7)
    for ax in axes[len(groups) :]:
        ax.set_visible(False)
    fig.suptitle("sweep: dots Monte Carlo with 95% Wilson interval, crosses exact")
    fig.tight_layout()
    if out is not None:
        save_figure(fig, out)
    return fig


# -------------------------------------------------------------------------------- CLI
def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a grid of strategy evaluations (maps x strategies x m x k x models) on Ray",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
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
        "--out", default="runs/sweep", metavar="DIR", help="output directory (default runs/sweep)"
    )
    p.add_argument("--no-figure", action="store_true", help="do not draw sweep.png")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    if args.retries is not None:
        if args.retries < 0:
            raise ValueError(f"--retries {args.retries} must be >= 0.")
        config = SweepConfig(**{**config.__dict__, "retries": args.retries})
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
