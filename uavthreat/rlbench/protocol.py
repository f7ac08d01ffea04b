"""The benchmark protocol: every (agent, task, seed) trained and flown on the frozen test maps.

:func:`run_benchmark` checks the suite's test-map checksums (:func:`~uavthreat.rlbench.suites.
verify_suite`), evaluates the reference once per task (the normaliser, ``OUT/reference/``),
runs every (agent, task, seed) whose result file ``OUT/runs/AGENT/TASK/seed_S.json`` is not
there yet (so an interrupted benchmark resumes), locally one after another or, with
``address``, as Ray tasks (one CPU each, as sweeps do), evaluates the user policies of
``policies`` (``module:callable`` objects with ``predict(observation)``, no training) on the
same test maps, and writes the outputs (:mod:`uavthreat.rlbench.outputs`).
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

from uavthreat.rlbench.recipes import AGENTS
from uavthreat.rlbench.runs import (
    evaluate_on_task,
    read_run,
    reference_path,
    run_header,
    run_matches,
    run_one,
    run_path,
    write_run,
)
from uavthreat.rlbench.suites import Suite, Task, get_suite, verify_suite
from uavthreat_env.atomic import prepare_out_dir, write_json

__all__ = ["run_benchmark", "load_policy", "check_agent_name", "BenchmarkResult"]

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


def load_policy(spec: str) -> Callable[..., Any]:
    """The callable of ``module:callable`` (or ``path/to/file.py:callable``)."""
    module_name, sep, attr = str(spec).rpartition(":")
    if not sep or not module_name or not attr:
        raise ValueError(
            f"--policy {spec!r} is not module:callable: give e.g. my_agents:make_policy."
        )
    try:
        if module_name.endswith(".py"):
            path = FilePath(module_name)
            if not path.is_file():
                raise ValueError(f"--policy {spec!r}: the file {module_name!r} does not exist.")
            mod_spec = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(mod_spec)  # type: ignore[arg-type]
            mod_spec.loader.exec_module(module)  # type: ignore[union-attr]
        else:
            if "" not in sys.path and os.getcwd() not in sys.path:
                sys.path.insert(0, os.getcwd())  # modules of the working directory
            module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"--policy {spec!r}: cannot import {module_name!r} ({exc}).") from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ValueError(f"--policy {spec!r}: {module_name!r} has no callable {attr!r}.")
    return fn


def _make_user_policy(fn: Callable[..., Any], seed: int, spec: str) -> Any:
    try:
        takes_seed = "seed" in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        takes_seed = False
    policy = fn(seed=seed) if takes_seed else fn()
    if not callable(getattr(policy, "predict", None)):
        raise ValueError(
            f"--policy {spec!r} returned {type(policy).__name__}, which has no "
            "predict(observation): return an object with predict()."
        )
    return policy


def _user_run(
    suite: Suite, task: Task, name: str, fn: Callable[..., Any], spec: str, seed: int
) -> dict[str, Any]:
    policy = _make_user_policy(fn, seed, spec)
    observation = getattr(policy, "observation", "grid")
    t0 = time.perf_counter()
    scores = evaluate_on_task(task, lambda i, sc: policy, observation)
    return {
        **run_header(suite, task, name, seed),
        "budget": None,
        "policy": spec,
        **scores,
        "train_seconds": 0.0,
        "eval_seconds": round(time.perf_counter() - t0, 3),
        "learning_curve": [],
    }


class BenchmarkResult(dict):
    """The ``results.json`` document (a dict), with ``ran`` and ``skipped`` run counts."""

    ran: int = 0
    skipped: int = 0


def _ray_run(suite: Suite, task: Task, agent: str, seed: int) -> dict[str, Any]:
    # a module-level function: what ray.remote ships to the workers
    return run_one(suite, task, agent, seed)


def _run_on_ray(address: str, todo: list, on_done: Callable) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError(
            "--address needs Ray: install it (the .venv-ray of `make test-ray`), or drop "
            "--address to run locally."
        ) from None
    started = False
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, logging_level="ERROR")
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=1)(_ray_run)
        pending = {remote.remote(*job[:4]): job for job in todo}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                job = pending.pop(ref)
                on_done(job, ray.get(ref))
    finally:
        if started:
            ray.shutdown()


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
) -> BenchmarkResult:
    """Run the protocol (module doc) and write its outputs to ``out``.

    Parameters
    ----------
    suite : name or Suite
    agents : list of recipe names (:data:`~uavthreat.rlbench.recipes.AGENTS`)
    seeds : int
        Runs per (agent, task): seeds ``0 .. seeds-1``.
    out : directory
    address : str, optional
        A Ray cluster (``auto`` or ``HOST:PORT``): the runs go to it as Ray tasks.
    policies : list of (name, "module:callable"), optional
        User policies evaluated without training, one run per seed.
    tasks : list of task names, optional
        Only these tasks of the suite (default: all).
    """
    s = get_suite(suite) if isinstance(suite, str) else suite
    say = progress or (lambda line: None)
    for a in agents:
        if a not in AGENTS:
            raise ValueError(f"--agents: {a!r} is not a known agent: use some of {list(AGENTS)}.")
    if len(set(agents)) != len(agents):
        raise ValueError(f"--agents {','.join(agents)} names an agent twice: name each once.")
    if not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"--seeds {seeds!r} must be an int >= 1.")
    chosen = [t for t in s.tasks if tasks is None or t.name in tasks]
    for name in tasks or []:
        if name not in [t.name for t in s.tasks]:
            raise ValueError(
                f"--tasks: {name!r} is not a task of suite {s.name!r}: it has "
                f"{[t.name for t in s.tasks]}."
            )
    user = []
    for name, spec in policies or []:
        user.append((check_agent_name(name), load_policy(spec), spec))
    verify_suite(s, [t.name for t in chosen])
    out_dir = prepare_out_dir(out)
    write_json(
        out_dir / "suite.json",
        {"suite": s.name, "version": s.version, "tasks": [t.to_dict() for t in s.tasks]},
    )
    t_start = time.perf_counter()
    for t in chosen:  # the normaliser: the reference on the test maps, once per task
        path = reference_path(out_dir, t.name)
        if not run_matches(read_run(path), s, t):
            write_run(path, run_one(s, t, "reference", 0))
        if read_run(path)["p_success"] <= 0:
            raise ValueError(
                f"task {t.name!r} of suite {s.name!r}: the reference never succeeds on its test "
                "episodes, so no score can be normalised by it: the task needs other maps."
            )
    todo = []
    skipped = 0
    for a in agents:
        for t in chosen:
            for seed in range(seeds):
                path = run_path(out_dir, a, t.name, seed)
                if run_matches(read_run(path), s, t):
                    skipped += 1
                else:
                    todo.append((s, t, a, seed, path))
    say(f"benchmark-rl: suite {s.name} v{s.version}, {len(todo)} runs to do, {skipped} done")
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
    todo_trained = [j for j in todo if j[2] != "reference"]
    if address is not None and todo_trained:
        _run_on_ray(address, todo_trained, on_done)
    else:
        for job in todo_trained:
            on_done(job, run_one(*job[:4]))
    ran = len(todo)
    for name, fn, spec in user:
        for t in chosen:
            for seed in range(seeds):
                path = run_path(out_dir, name, t.name, seed)
                rec = read_run(path)
                if run_matches(rec, s, t) and rec.get("policy") == spec:
                    skipped += 1
                    continue
                rec = _user_run(s, t, name, fn, spec, seed)
                write_run(path, rec)
                ran += 1
                say(f"{name} on {t.name}, seed {seed}: P(>={rec['k']}) = {rec['p_success']:.3f}")
    from uavthreat.rlbench.outputs import write_outputs

    result = BenchmarkResult(write_outputs(out_dir, s, figures=figures))
    result.ran = ran
    result.skipped = skipped
    say(f"benchmark-rl: wrote {out_dir} in {time.perf_counter() - t_start:.0f} s")
    return result
