"""The benchmark protocol: every (agent, task, seed) trained and flown on the frozen test maps.

:func:`run_benchmark` checks the suite's test-map checksums (:func:`~uavthreat.rlbench.suites.
verify_suite`), evaluates the reference once per task (the normaliser, ``OUT/reference/``) and
its clairvoyant ceiling on the same episodes (``OUT/ceiling/``, :mod:`uavthreat.rlbench.ceiling`),
runs every (agent, task, seed) whose result file ``OUT/runs/AGENT/TASK/seed_S.json`` is not
there yet (so an interrupted benchmark resumes; a record whose content no longer matches its
sha256 is named and run again), locally one after another or, with ``address``, as Ray tasks
(one CPU each, as sweeps do; there the references of all tasks run side by side first, then
the ceilings beside the trained runs), evaluates the user policies of ``policies``
(``module:callable`` objects with ``predict(observation)``, no training) on the same test
maps, each run in a child process with a timeout (:mod:`uavthreat.rlbench.policy_worker`: a
policy that raises, exits or hangs makes a failed run, recorded in ``OUT/failures.json`` and
run again next time, not a crash), and writes the outputs (:mod:`uavthreat.rlbench.outputs`).
``seeds`` is at most :data:`MAX_SEEDS`.
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Callable
from typing import Any

from uavthreat.rlbench.ceiling import ceiling_path, ceiling_record
from uavthreat.rlbench.pinned import suite_configs
from uavthreat.rlbench.pinned_runs import run_job
from uavthreat.rlbench.policy_worker import (
    DEFAULT_RUN_TIMEOUT,
    MAX_RUN_TIMEOUT,
    PolicyWorker,
    RunFailed,
    check_policy_spec,
)
from uavthreat.rlbench.recipes import AGENTS
from uavthreat.rlbench.runs import (
    check_run,
    failed_record,
    read_run,
    reference_path,
    run_matches,
    run_path,
    write_run,
)
from uavthreat.rlbench.suites import Suite, Task, get_suite, verify_suite
from uavthreat_env.atomic import prepare_out_dir, write_json

__all__ = [
    "run_benchmark",
    "check_agent_name",
    "BenchmarkResult",
    "MAX_SEEDS",
    "FAILURES",
    "DEFAULT_RUN_TIMEOUT",
]

#: Most runs per (agent, task) (``--seeds``): far beyond what any study runs (a trained
#: recipe takes minutes per run), and the run list stays small.
MAX_SEEDS = 1000
#: The failed runs of user policies of the last benchmark, ``OUT/failures.json``.
FAILURES = "failures.json"

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}$")


def check_agent_name(name: str, flag: str = "--name") -> str:
    """A name usable as a directory and a leaderboard row; not one of the recipes."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(
            f"{flag} {name!r} is not a usable agent name: give letters, digits, '_', '.', '+', "
            "'-' (at most 64, starting with a letter or digit)."
        )
    if name in AGENTS:
        raise ValueError(f"{flag} {name!r} is a recipe of the benchmark: give another name.")
    return name


class BenchmarkResult(dict):
    """The ``results.json`` document (a dict), with ``ran`` and ``skipped`` run counts and
    the ``failed`` runs (``{"agent", "task", "seed", "policy", "error"}``, as ``failures.json``)."""

    ran: int = 0
    skipped: int = 0
    failed: tuple | list[dict[str, Any]] = ()


def _ray_run(suite: Suite, task: Task, agent: str, seed: int) -> dict[str, Any]:
    # module-level functions: what ray.remote ships to the workers
    return run_job(suite, task, agent, seed)


def _ray_ceiling(suite: Suite, task: Task) -> dict[str, Any]:
    return ceiling_record(suite, task)


class _Jobs:
    """Calls ``fn(*args)`` of a phase of the benchmark, locally one after another or, with
    ``address``, as Ray tasks of one CPU each, handing each result to its ``done(result)`` as
    it arrives. One Ray session for the whole benchmark (:meth:`close` ends one it started)."""

    def __init__(self, address: str | None) -> None:
        self.ray: Any = None
        self.started = False
        if address is None:
            return
        if address != "local":  # a cluster elsewhere: refused at once if nothing listens there
            from uavthreat.experiments.sweeps.runners import (
                DEFAULT_CONNECT_TIMEOUT,
                probe_ray_address,
            )

            probe_ray_address(
                address, DEFAULT_CONNECT_TIMEOUT, "give --address local, or drop --address"
            )
        try:
            import ray
        except ImportError:
            raise ValueError(
                "--address needs Ray: install it (the .venv-ray of `make test-ray`), or drop "
                "--address to run locally."
            ) from None
        if not ray.is_initialized():
            ray.init(address=address, include_dashboard=False, logging_level="ERROR")
            self.started = True
        self.ray = ray

    def run(self, calls: list[tuple[Callable, tuple, Callable[[Any], None]]]) -> None:
        if self.ray is None:
            for fn, args, done in calls:
                done(fn(*args))
            return
        ray = self.ray
        remote = {fn: ray.remote(num_cpus=1, max_retries=1)(fn) for fn, _, _ in calls}
        pending = {remote[fn].remote(*args): done for fn, args, done in calls}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                pending.pop(ref)(ray.get(ref))

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()


def _usable(path: Any, suite: Suite, task: Task, say: Callable[[str], None]) -> dict | None:
    """The finished record in ``path`` of ``task``, or None (saying why, if it is there)."""
    rec, why = check_run(path)
    if rec is not None and not run_matches(rec, suite, task):
        rec, why = None, "a run of another suite version, other test maps or another pinned config"
    if rec is not None and rec.get("failed"):
        rec, why = None, "a failed run"
    if why:
        say(f"benchmark-rl: {os.fspath(path)}: {why}: running it again")
    return rec


def _user_runs(
    suite: Suite,
    chosen: list[Task],
    seeds: int,
    out_dir: Any,
    user: list[tuple[str, str, PolicyWorker]],
    say: Callable[[str], None],
) -> tuple[int, int, list[dict[str, Any]]]:
    """Every (user policy, task, seed) not done yet, each in the policy's worker:
    ``(ran, skipped, failures)``."""
    ran = skipped = 0
    failures: list[dict[str, Any]] = []
    for name, spec, worker in user:
        for t in chosen:
            for seed in range(seeds):
                path = run_path(out_dir, name, t.name, seed)
                rec = _usable(path, suite, t, say)
                if rec is not None and rec.get("policy") == spec:
                    skipped += 1
                    continue
                try:
                    rec = worker.run((suite, t, name, seed))
                except RunFailed as exc:
                    rec = failed_record(suite, t, name, seed, spec, str(exc))
                    failures.append(
                        {
                            "agent": name,
                            "task": t.name,
                            "seed": seed,
                            "policy": spec,
                            "error": str(exc),
                        }
                    )
                    say(f"{name} on {t.name}, seed {seed}: FAILED: {exc}")
                else:
                    say(
                        f"{name} on {t.name}, seed {seed}: P(>={rec['k']}) = {rec['p_success']:.3f}"
                    )
                write_run(path, rec)
                ran += 1
    return ran, skipped, failures


def run_benchmark(
    suite: str | Suite,
    agents: list[str],
    seeds: int,
    out: str | os.PathLike,
    *,
    address: str | None = None,
    policies: list[tuple[str, str]] | None = None,
    tasks: list[str] | None = None,
    progress: Callable[[str], None] | None = None,
    figures: bool = True,
    run_timeout: float = DEFAULT_RUN_TIMEOUT,
) -> BenchmarkResult:
    """Run the protocol (module doc) and write its outputs to ``out``.

    Parameters
    ----------
    suite : name or Suite
    agents : list of recipe names (:data:`~uavthreat.rlbench.recipes.AGENTS`)
    seeds : int
        Runs per (agent, task): seeds ``0 .. seeds-1``, at most :data:`MAX_SEEDS`.
    out : directory
    address : str, optional
        A Ray cluster (``auto``, ``HOST:PORT``, or ``local``: one started here): the runs go to
        it as Ray tasks.
    policies : list of (name, "module:callable"), optional
        User policies evaluated without training, one run per seed.
    tasks : list of task names, optional
        Only these tasks of the suite (default: all).
    run_timeout : float
        Seconds one run of a user policy may take (:data:`DEFAULT_RUN_TIMEOUT`); a run that
        takes longer is a failed run.
    """
    s = get_suite(suite) if isinstance(suite, str) else suite
    say = progress or (lambda line: None)
    pinned = suite_configs(s)
    for a in agents:
        if pinned is not None:
            pinned.agent(a)  # an agent without a pinned config is refused, naming the file's
        elif a not in AGENTS:
            raise ValueError(f"--agents: {a!r} is not a known agent: use some of {list(AGENTS)}.")
    if len(set(agents)) != len(agents):
        raise ValueError(f"--agents {','.join(agents)} names an agent twice: name each once.")
    if type(seeds) is not int or not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(
            f"--seeds {seeds!r} must be an int from 1 to {MAX_SEEDS} (runs per agent and task)."
        )
    if isinstance(run_timeout, bool) or not isinstance(run_timeout, int | float):
        raise ValueError(f"--run-timeout {run_timeout!r} is not a number of seconds.")
    if not (math.isfinite(run_timeout) and 0 < run_timeout <= MAX_RUN_TIMEOUT):
        raise ValueError(
            f"--run-timeout {run_timeout!r} must be a number of seconds in (0, "
            f"{MAX_RUN_TIMEOUT:g}] (30 days; the clock of a wait takes no more)."
        )
    chosen = [t for t in s.tasks if tasks is None or t.name in tasks]
    for name in tasks or []:
        if name not in [t.name for t in s.tasks]:
            raise ValueError(
                f"--tasks: {name!r} is not a task of suite {s.name!r}: it has "
                f"{[t.name for t in s.tasks]}."
            )
    names = [check_agent_name(name) for name, _ in policies or []]
    if len(set(names)) != len(names):
        raise ValueError(f"--name {','.join(names)} names a policy twice: name each once.")
    for _, spec in policies or []:
        check_policy_spec(spec)
    verify_suite(s, [t.name for t in chosen])
    workers = [PolicyWorker(spec, run_timeout) for _, spec in policies or []]
    try:
        for w in workers:  # the modules are imported there, side by side ...
            w.launch()
        for w in workers:  # ... and refused before anything is written
            w.start()
        user = [(n, w.spec, w) for n, w in zip(names, workers, strict=True)]
        return _run(s, chosen, agents, seeds, out, address, user, say, figures)
    finally:
        for w in workers:  # all asked to end, then each waited for
            w.stop()
        for w in workers:
            w.close()


def _task_records(s: Suite, chosen: list[Task], out_dir: Any, jobs: _Jobs, say: Callable) -> None:
    """The normaliser of every task: the reference on its test maps (all tasks together on
    Ray), checked to succeed somewhere before anything is trained."""
    calls = []
    for t in chosen:
        path = reference_path(out_dir, t.name)
        if _usable(path, s, t, say) is None:
            calls.append((_ray_run, (s, t, "reference", 0), lambda rec, p=path: write_run(p, rec)))
    jobs.run(calls)
    for t in chosen:
        if read_run(reference_path(out_dir, t.name))["p_success"] <= 0:
            raise ValueError(
                f"task {t.name!r} of suite {s.name!r}: the reference never succeeds on its test "
                "episodes, so no score can be normalised by it: the task needs other maps."
            )


def _ceiling_calls(s: Suite, chosen: list[Task], out_dir: Any, say: Callable) -> list[tuple]:
    """The clairvoyant ceiling of every task not yet computed, on the reference's episodes."""
    calls = []
    for t in chosen:
        path = ceiling_path(out_dir, t.name)
        if _usable(path, s, t, say) is None:
            calls.append((_ray_ceiling, (s, t), lambda rec, p=path: write_run(p, rec)))
    return calls


def _trained_todo(s, chosen, agents, seeds, out_dir, say) -> tuple[list[tuple], int]:
    """The (suite, task, agent, seed, path) runs not done yet, and the count of those done."""
    pinned = suite_configs(s)
    todo = []
    skipped = 0
    for a in agents:
        for t in chosen:
            if pinned is not None and not pinned.agent(a).applies_to(t):
                continue  # e.g. MAPPO on the team tasks only
            for seed in range(seeds):
                path = run_path(out_dir, a, t.name, seed)
                if _usable(path, s, t, say) is not None:
                    skipped += 1
                else:
                    todo.append((s, t, a, seed, path))
    say(f"benchmark-rl: suite {s.name} v{s.version}, {len(todo)} runs to do, {skipped} done")
    return todo, skipped


def _run(s, chosen, agents, seeds, out, address, user, say, figures) -> BenchmarkResult:
    """:func:`run_benchmark` after its checks: the runs, then the outputs."""
    jobs = _Jobs(address)  # a cluster that cannot be reached is refused before anything is written
    try:
        return _run_all(s, chosen, agents, seeds, out, jobs, user, say, figures)
    finally:
        jobs.close()


def _run_all(s, chosen, agents, seeds, out, jobs, user, say, figures) -> BenchmarkResult:
    out_dir = prepare_out_dir(out)
    write_json(
        out_dir / "suite.json",
        {"suite": s.name, "version": s.version, "tasks": [t.to_dict() for t in s.tasks]},
    )
    pinned = suite_configs(s)
    if pinned is not None:  # the configs the runs train with, beside their results
        write_json(out_dir / "configs.json", {"sha256": pinned.sha256, **pinned.document})
    t_start = time.perf_counter()
    _task_records(s, chosen, out_dir, jobs, say)
    todo, skipped = _trained_todo(s, chosen, agents, seeds, out_dir, say)
    count = [0]

    def on_done(job: tuple, record: dict[str, Any]) -> None:
        write_run(job[4], record)
        count[0] += 1
        say(
            f"[{count[0]}/{len(todo)}] {job[2]} on {job[1].name}, seed {job[3]}: "
            f"P(>={record['k']}) = {record['p_success']:.3f} "
            f"({record['train_seconds'] + record['eval_seconds']:.1f} s)"
        )

    # The reference is deterministic (a planner on the same episodes): each of its runs is
    # its one evaluation of the task, the normaliser, under the run's seed.
    for job in [j for j in todo if j[2] == "reference"]:
        on_done(job, {**read_run(reference_path(out_dir, job[1].name)), "seed": job[3]})
    calls = [
        (_ray_run, job[:4], lambda rec, job=job: on_done(job, rec))
        for job in todo
        if job[2] != "reference"
    ]
    # the ceilings (not needed to train) beside the trained runs, first in the queue
    jobs.run([*_ceiling_calls(s, chosen, out_dir, say), *calls])
    for t in chosen:
        c = read_run(ceiling_path(out_dir, t.name))
        say(
            f"benchmark-rl: {t.name}: reference {c['reference']['mean']:.3f}, ceiling "
            f"{c['ceiling']['mean']:.3f}, headroom {c['headroom']['mean']:.3f}"
            + (" (match-only)" if c["match_only"] else "")
        )
    ran, user_skipped, failures = _user_runs(s, chosen, seeds, out_dir, user, say)
    from uavthreat.rlbench.outputs import write_outputs

    write_json(out_dir / FAILURES, failures)
    result = BenchmarkResult(write_outputs(out_dir, s, figures=figures))
    result.ran = len(todo) + ran
    result.skipped = skipped + user_skipped
    result.failed = failures
    say(f"benchmark-rl: wrote {out_dir} in {time.perf_counter() - t_start:.0f} s")
    return result
