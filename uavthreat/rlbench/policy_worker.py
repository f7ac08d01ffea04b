"""User policies (``--policy module:callable``) run in a child process, one run at a time.

The benchmark runs code it does not know. :class:`PolicyWorker` imports the policy's module in
a child process (``spawn``, as the sweeps' workers) and evaluates each run there, so that
whatever the policy does becomes a **failed run** with a reason, recorded and reported, never
the end of the benchmark: an exception or ``SystemExit`` (any code) in the callable or in
``predict``, a child that dies (``os._exit``, a crash in native code, killed) or a run that does
not finish within the run timeout (the child is killed and a new one started for the next
run). A module that cannot be imported, or has no such callable, is refused before any run
(:class:`ValueError` naming ``--policy``). The child takes SIGINT as a kill (Ctrl-C ends it at
once and quietly; the parent ends the benchmark) and dies with the parent, even on ``kill -9``.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

from uavthreat.rlbench.runs import evaluate_on_task, run_header
from uavthreat.rlbench.suites import Suite, Task

__all__ = [
    "RunFailed",
    "PolicyWorker",
    "DEFAULT_RUN_TIMEOUT",
    "STARTUP_TIMEOUT",
    "check_policy_spec",
    "load_policy",
    "user_run",
]

#: Seconds one run of a user policy may take (``--run-timeout``): the evaluation on every test
#: map of a task; a run that takes longer is failed and its process ended.
DEFAULT_RUN_TIMEOUT = 3600.0
#: The longest ``--run-timeout`` [s]: 30 days (a wait of 1e10 s overflows the system clock).
MAX_RUN_TIMEOUT = 30 * 86400.0
#: Seconds for the child to start and import the policy's module (beyond the run timeout).
STARTUP_TIMEOUT = 120.0


class RunFailed(Exception):
    """One run of a user policy failed; the message says how (not a bad input: a result)."""


def check_policy_spec(spec: str) -> tuple[str, str]:
    """``(module, callable)`` of ``module:callable``; ``ValueError`` for another form."""
    module_name, sep, attr = str(spec).rpartition(":")
    if not sep or not module_name or not attr:
        raise ValueError(
            f"--policy {spec!r} is not module:callable: give e.g. my_agents:make_policy."
        )
    return module_name, attr


def load_policy(spec: str) -> Callable[..., Any]:
    """The callable of ``module:callable`` (or ``path/to/file.py:callable``).

    This runs the module's code: the benchmark calls it in the child of a
    :class:`PolicyWorker` only.
    """
    module_name, attr = check_policy_spec(spec)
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


def make_user_policy(fn: Callable[..., Any], seed: int, spec: str) -> Any:
    """``fn(seed=seed)`` (or ``fn()``), which must have ``predict``."""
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


def user_run(
    suite: Suite, task: Task, name: str, seed: int, fn: Callable[..., Any], spec: str
) -> dict[str, Any]:
    """The run record of the user policy ``fn`` (``--policy spec``, ``--name name``) on
    ``task`` with ``seed``: the policy evaluated on the task's test maps, no training."""
    policy = make_user_policy(fn, seed, spec)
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


def _describe(exc: BaseException) -> str:
    text = " ".join(str(exc).split())[:300]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _serve(conn: Any, spec: str, parent_pid: int) -> None:
    """The child: import the policy, say ready, then answer each job with its record."""
    from uavthreat.experiments.sweeps.runners import exit_with_parent

    exit_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends it at once, with no traceback
    try:
        fn = load_policy(spec)
    except ValueError as exc:
        conn.send(("refused", str(exc)))
        return
    except BaseException as exc:  # the module's own code raised (SystemExit included)
        conn.send(("refused", f"--policy {spec!r}: importing it raised {_describe(exc)}."))
        return
    conn.send(("ready", None))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            answer = ("ok", user_run(*job, fn, spec))
        except BaseException as exc:  # whatever the policy raised, SystemExit(0) included
            answer = ("failed", f"the policy raised {_describe(exc)}")
        try:
            conn.send(answer)
        except Exception as exc:  # e.g. a record that cannot be sent
            conn.send(("failed", f"its result could not be returned ({_describe(exc)})"))


class PolicyWorker:
    """A child process that evaluates the runs of one user policy (module doc).

    :meth:`start` imports the policy there (a refusal is a ``ValueError``); :meth:`run`
    evaluates one ``(suite, task, name, seed)`` and returns its record, or raises
    :class:`RunFailed`; :meth:`close` ends the child.
    """

    def __init__(self, spec: str, run_timeout: float = DEFAULT_RUN_TIMEOUT) -> None:
        self.spec = spec
        self.run_timeout = float(run_timeout)
        self._ctx = multiprocessing.get_context("spawn")
        self._proc: Any = None
        self._conn: Any = None
        self._ready = False

    def launch(self) -> None:
        """Start the child, which imports the policy (:meth:`start` waits for it)."""
        if self._proc is not None:
            return
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(
            target=_serve, args=(child, self.spec, os.getpid()), name="uavthreat-policy"
        )
        proc.daemon = True
        proc.start()
        child.close()
        self._proc, self._conn = proc, parent
        self._ready = False

    def start(self) -> None:
        """Start the child and import the policy: ``ValueError`` if it cannot be used."""
        self.launch()
        if self._ready:
            return
        status, payload = self._answer(self.run_timeout + STARTUP_TIMEOUT, starting=True)
        if status != "ready":
            self.close()
            raise ValueError(
                payload if status == "refused" else f"--policy {self.spec!r}: {payload}."
            )
        self._ready = True

    def run(self, job: tuple) -> dict[str, Any]:
        """The record of one run, or :class:`RunFailed` (the child is replaced if it is lost)."""
        try:
            self.start()  # a new child after a run that ended the last one
            try:
                self._conn.send(job)
            except OSError:  # the child is gone since its last run
                self._kill()
                self.start()
                self._conn.send(job)
        except (ValueError, OSError) as exc:  # the policy no longer imports, or no pipe
            raise RunFailed(f"its process could not be started again ({exc})") from None
        status, payload = self._answer(self.run_timeout)
        if status != "ok":
            raise RunFailed(payload)
        return payload

    def _answer(self, timeout: float, starting: bool = False) -> tuple[str, Any]:
        what = "importing the policy" if starting else "the run"
        try:
            if not self._conn.poll(timeout):
                self._kill()
                hint = (
                    ""
                    if starting
                    else " (a policy that hangs, or one that needs a larger --run-timeout)"
                )
                return "failed", f"{what} did not finish within {timeout:g} s{hint}"
            return self._conn.recv()
        except (EOFError, OSError):  # the child died: os._exit, a crash, a kill
            code = self._kill()
            return (
                "failed",
                f"the process running the policy ended during {what} (exit code {code})",
            )

    def _kill(self) -> int | None:
        proc, self._proc = self._proc, None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if proc is None:
            return None
        if proc.is_alive():
            proc.kill()
        proc.join(10)
        return proc.exitcode

    def stop(self) -> None:
        """Ask the child to end (without waiting: :meth:`close` waits)."""
        if self._proc is not None and self._conn is not None:
            try:
                self._conn.send(None)
            except OSError:
                pass

    def close(self) -> None:
        """End the child: :meth:`stop`, a few seconds to end, then a kill."""
        self.stop()
        if self._proc is not None:
            self._proc.join(5)
        self._kill()

    def __enter__(self) -> PolicyWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
