"""Running a sweep: the cells on Ray or in local processes, their records, table and figure.

By default every cell is a Ray task (``ray.init()``: a new local Ray instance, or an
``address`` to join a running cluster); the ``"local"`` backend runs the cells in this process
(or ``workers`` local processes) and needs no Ray. Ray schedules and retries (application
errors included); this module only submits the cells and collects their results as they
complete, appending each record to ``cells.jsonl`` as it arrives.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from uavthreat.experiments.figures import plot_sweep
from uavthreat.experiments.sweeps.cells import (
    SweepCell,
    check_cell_scenarios,
    expand_cells,
    record_problem,
    run_cell,
)
from uavthreat.experiments.sweeps.records import SweepRecordError, append_record, read_records
from uavthreat.experiments.sweeps.sweep_config import SweepConfig, SweepConfigError
from uavthreat_env.atomic import prepare_out_dir, write_csv, write_json
from uavthreat_env.validation import check_choice, check_int, check_real

__all__ = [
    "DONE_STATUSES",
    "FAILURES",
    "FIGURE",
    "RECORDS",
    "TABLE",
    "DEFAULT_CONNECT_TIMEOUT",
    "SweepResult",
    "WorkerDiedError",
    "describe_cell",
    "probe_ray_address",
    "exit_with_parent",
    "failure_record",
    "record_summary",
    "run_sweep",
    "table_rows",
]

RECORDS = "cells.jsonl"
TABLE = "sweep.csv"
FIGURE = "sweep.png"
FAILURES = "failures.json"
#: Seconds to wait for the Ray cluster at ``address`` before giving up (``--connect-timeout``).
DEFAULT_CONNECT_TIMEOUT = 30.0
#: Statuses of finished cells (a cell without paths is a result, not a failure).
DONE_STATUSES = ("ok", "no-paths")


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


def failure_record(cell: SweepCell, exc: BaseException, attempts: int) -> dict[str, Any]:
    """The record of a cell that failed ``attempts`` times: the task's own error and traceback."""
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


class WorkerDiedError(RuntimeError):
    """The process evaluating a cell died (killed, out of memory, ``os._exit``, a crash)."""


def _run_local(cells, task, retries, workers, on_done, on_fail, say=None) -> None:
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
    # no more processes than cells (a pool of 10**30 workers is an OverflowError of multiprocessing)
    workers = min(workers, len(cells))
    _run_pool(cells, task, retries, workers, on_done, on_fail, say or (lambda line: None))


def _run_pool(cells, task, retries, workers, on_done, on_fail, say) -> None:
    """The cells on ``workers`` processes; a pool broken by a dying worker is rebuilt.

    At most ``workers`` cells are in flight, so a cell lost with a broken pool was running.
    When several were, the pool cannot tell which one killed its worker: they are run again
    one at a time (without counting an attempt), and a cell that breaks the pool while alone
    has its attempt counted, as for an exception. Each death is one line to ``say``; the
    workers take SIGINT as the kill it is (:func:`_start_worker`), so neither Ctrl-C nor a
    signal to one worker leaves a traceback of multiprocessing's.
    """
    import multiprocessing
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    # spawn, not fork: a forked child would inherit the parent's threads (numba, tqdm) mid-state.
    ctx = multiprocessing.get_context("spawn")
    queue = deque((cell, 1) for cell in cells)  # (cell, attempt) not yet submitted
    suspects: deque = deque()  # lost with a broken pool beside others: run alone
    pending: dict = {}

    def new_pool() -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=_start_worker,
            initargs=(os.getpid(),),
        )

    def retry_or_fail(cell, attempt, exc) -> None:
        if attempt > retries:
            on_fail(cell, exc, attempt)
        else:
            queue.appendleft((cell, attempt + 1))

    pool = new_pool()

    def submit(item) -> None:
        nonlocal pool
        try:
            pending[pool.submit(task, item[0])] = item
        except BrokenProcessPool:  # a worker died while idle
            if pending:  # the next wait reports them lost; this one is not counted
                suspects.appendleft(item)
                return
            say(f"sweep: a worker process died ({_CAUSES}) while idle: a new pool is started")
            pool.shutdown(wait=True, cancel_futures=True)
            pool = new_pool()
            pending[pool.submit(task, item[0])] = item

    try:
        while queue or suspects or pending:
            if suspects:  # alone in the pool, until each suspect is cleared or convicted
                if not pending:
                    submit(suspects.popleft())
            else:
                while queue and len(pending) < workers and not suspects:
                    submit(queue.popleft())
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            lost = []
            for fut in done:
                cell, attempt = pending.pop(fut)
                try:
                    rec = fut.result()
                except BrokenProcessPool:
                    lost.append((cell, attempt))
                except Exception as exc:
                    retry_or_fail(cell, attempt, exc)
                else:
                    on_done(cell, rec)
            if lost:
                # every future of a broken pool fails: collect them all, then start a new pool
                lost += list(pending.values())
                pending.clear()
                again = "it runs again" if len(lost) == 1 else "they run again, one at a time"
                cells_lost = ", ".join(describe_cell(c) for c, _ in lost)
                say(f"sweep: a worker process died ({_CAUSES}); in flight: {cells_lost}: {again}")
                pool.shutdown(wait=True, cancel_futures=True)
                pool = new_pool()
                if len(lost) == 1:
                    cell, attempt = lost[0]
                    retry_or_fail(cell, attempt, WorkerDiedError(_DIED))
                else:
                    suspects.extend(lost)
    except BaseException:
        for fut in pending:
            fut.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


_CAUSES = "killed, out of memory, os._exit or a crash in native code"
_DIED = f"the worker process evaluating the cell died ({_CAUSES})"


def _start_worker(parent_pid: int) -> None:
    """Pool initializer: :func:`exit_with_parent`, and SIGINT back to its default action.

    A worker that Ctrl-C (or ``kill -INT``) reaches while it waits for a cell would otherwise
    raise KeyboardInterrupt inside multiprocessing and print its traceback; with the default
    action it ends at once and quietly, even inside compiled code. The sweep's own process
    handles the interrupt (or, for one worker, sees it die and runs its cells again).
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    exit_with_parent(parent_pid)


def exit_with_parent(parent_pid: int) -> None:
    """Pool initializer: end this worker when the sweep's process ends, even by ``kill -9``.

    A pool worker blocks on its task pipe, whose other end it holds itself, so it would
    never see the parent go. On Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` makes the kernel
    kill it; elsewhere (and as a backstop) a daemon thread polls the parent's pid.
    """
    import signal
    import sys
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # no libc prctl: the thread below does it
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def probe_ray_address(
    address: str, timeout: float, hint: str = "run the sweep with --local"
) -> None:
    """Refuse at once a ``HOST:PORT`` where nothing listens (``ray.init`` would wait minutes),
    and an address that is not ``auto`` or ``HOST:PORT``; ``hint``: what else the user can do."""
    import socket

    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(
            f"--address {address!r} is not auto or HOST:PORT (e.g. 10.0.0.5:6379): give one, "
            f"or {hint}."
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(
            f"cannot reach the Ray cluster at --address {address!r} ({exc.strerror or exc}): "
            f"start it there with 'ray start --head', or {hint}."
        ) from None


_PROBE = """
import sys
import ray

print("imported", flush=True)
ray.init(address=sys.argv[1], include_dashboard=False, logging_level="ERROR")
ray.shutdown()
"""


def _probe_cluster(address: str, timeout: float) -> None:
    """Join the cluster at ``address`` from a child process first, for at most ``timeout`` s.

    ``ray.init`` waits without end for a cluster that accepts connections but does not
    answer, and cannot be interrupted (a thread left inside Ray's core crashes the
    interpreter at exit): a child process can be killed. Its ``import ray`` is not counted.
    """
    import select
    import subprocess

    proc = subprocess.Popen(
        [sys.executable, "-c", _PROBE, address],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        if select.select([proc.stdout], [], [], 300)[0]:  # importing ray: generous
            proc.stdout.readline()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            raise ValueError(
                f"Ray did not connect to the cluster at --address {address!r} within "
                f"{timeout:g} s (--connect-timeout): check the address and that the cluster "
                "is up, or raise --connect-timeout."
            ) from None
        if proc.returncode != 0:
            lines = [x for x in proc.stderr.read().splitlines() if x.strip()]
            last = lines[-1] if lines else f"exit code {proc.returncode}"
            raise ValueError(f"cannot join the Ray cluster at --address {address!r}: {last}")
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def _connect_ray(address: str | None, num_cpus: int | None, timeout: float):
    """Import Ray and join ``address`` (or start a local instance): ``(ray, started)``.

    Done before the sweep writes anything, so that a cluster that cannot be reached leaves
    no table behind.
    """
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
        if address is not None:
            probe_ray_address(address, timeout)  # nothing listens: at once
            _probe_cluster(address, timeout)  # listens but does not answer: within timeout
        ray.init(**kwargs)
        started = True
    return ray, started


def _run_ray(ray, started, cells, task, retries, on_done, on_fail) -> None:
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


# A driver's keywords and numpy docstring: alike in shape to rlbench.protocol's only.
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
    connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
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
        The cell evaluator, :func:`uavthreat.experiments.sweeps.run_cell` by default (a hook for other evaluations and
        for tests); it must be picklable for Ray and for ``workers > 1``.
    progress : callable, optional
        Called with one line of text per finished or failed cell.
    figure : bool
        Draw ``sweep.png``.
    connect_timeout : float
        Ray backend with ``address``: seconds to wait for the cluster to answer before a
        ``ValueError`` says it did not (probed from a child process, which can be killed);
        ``HOST:PORT`` where nothing listens is refused at once.

    Returns
    -------
    SweepResult
        The records of every cell (those of failed cells have ``status = "failed"``).
    """
    check_choice("backend", backend, ("ray", "local"))
    if workers is not None:
        check_int("workers", workers, lo=1, hint="give None or an int >= 1")
    if backend == "local" and address is not None:
        raise ValueError(f"address={address!r} applies to the Ray backend only, not to 'local'.")
    check_real(
        "connect_timeout", connect_timeout, lo=0.0, hint="give the seconds to wait, a number > 0"
    )
    if connect_timeout <= 0:
        raise ValueError(f"connect_timeout={connect_timeout!r} must be > 0 seconds.")
    task = task or run_cell
    t0 = time.perf_counter()
    out = prepare_out_dir(out_dir, [RECORDS, TABLE, FAILURES])
    records_path = out / RECORDS
    cells = expand_cells(config)
    if not cells:
        raise SweepConfigError(
            "the config has no cells (every k exceeds every n_uavs): give some k <= n_uavs."
        )
    stored = read_records(records_path)
    records: dict[str, dict[str, Any]] = {}
    todo = []
    for cell in cells:
        rec = stored.get(cell.cell_id)
        if rec is not None and rec.get("status") in DONE_STATUSES:
            problem = record_problem(rec, cell)
            if problem:
                raise SweepRecordError(
                    f"{records_path} holds a corrupt record of cell {cell.cell_id} ({problem}): "
                    "delete that line to recompute the cell, or give another --out."
                )
            records[cell.cell_id] = rec
        else:
            todo.append(cell)
    if todo and task is run_cell:
        check_cell_scenarios(todo)  # bad scenario params: one clear error, not failed cells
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
        say(f"[{len(records)}/{total}] {describe_cell(cell)}: {record_summary(rec)}")

    def on_fail(cell: SweepCell, exc: BaseException, attempts: int) -> None:
        fail = failure_record(cell, exc, attempts)
        failures.append(fail)
        records[cell.cell_id] = fail
        say(f"[FAILED after {attempts} attempts] {describe_cell(cell)}: {fail['error']}")

    ray = started = None
    if todo and backend == "ray":
        ray, started = _connect_ray(address, workers, connect_timeout)
    try:
        if todo:
            if backend == "local":
                _run_local(todo, task, config.retries, workers or 1, on_done, on_fail, say)
            else:
                _run_ray(ray, started, todo, task, config.retries, on_done, on_fail)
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


def describe_cell(cell: SweepCell) -> str:
    """One line naming a cell, for progress messages."""
    return (
        f"{cell.map_label} {cell.strategy} m={cell.n_uavs} k={cell.k} {cell.model} "
        f"{cell.episodes} ep"
    )


def record_summary(rec: Mapping[str, Any]) -> str:
    """The result of a record in a few words, for progress messages."""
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
