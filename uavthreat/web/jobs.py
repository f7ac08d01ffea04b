"""Heavy work of the planning page off the request path: Monte Carlo checks, slow plans, replays.

A :class:`Job` runs on a worker thread of its kind (:data:`WORKERS`: one each for Monte Carlo,
plans that need ``optimize`` or a report, and replays), so at most a few heavy computations
share the machine's cores with the fast plans of the edits, and a long Monte Carlo run never
holds up a replay. A kind keeps at most :data:`MAX_QUEUED` jobs waiting; more are refused
with a 503. A job reports its progress (``done`` of ``total`` steps: Monte Carlo batches,
strategies, replay steps) and stops at its next step once cancelled, raising
:class:`JobCancelled` from :meth:`Job.step` inside the work.

The page polls ``GET /api/jobs/{id}`` and cancels with ``POST /api/jobs/{id}/cancel``; an
endpoint that answers synchronously waits for a place in the queue and then for the job,
without holding a thread (:meth:`JobBoard.run`).
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Awaitable, Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import anyio

from uavthreat.web.mission import WebError

__all__ = ["Job", "JobBoard", "JobCancelled", "WORKERS", "KEEP", "MAX_QUEUED", "INTERNAL_ERROR"]

#: Worker threads per kind of job.
WORKERS = {"montecarlo": 1, "plan": 1, "simulate": 1}
#: Finished jobs remembered per kind for polling (a replay's frames can be tens of MB).
KEEP = {"montecarlo": 32, "plan": 16, "simulate": 2}
#: Most jobs of one kind queued or running at once.
MAX_QUEUED = 8
#: The message of a job that failed by a bug (its traceback is in the server's log).
INTERNAL_ERROR = "internal error (a bug): the server logged it; please report it."
#: Longest a job's work keeps the interpreter from the request threads between steps [s].
YIELD_EVERY = 0.001
_log = logging.getLogger("uavthreat.web")


class JobCancelled(Exception):
    """Raised inside a job's work at its next step after :meth:`Job.cancel`."""


class Job:
    """One piece of background work: its state, progress and result.

    ``work(job)`` returns the result (JSON-ready); it calls :meth:`step` as it progresses.
    ``meta`` holds what the page needs to tie the result to a plan (hashes of the mission and
    the plans, set by the work when known).
    """

    def __init__(
        self,
        kind: str,
        work: Callable[[Job], Any],
        *,
        total: int = 1,
        settings: dict[str, Any] | None = None,
        meta: dict[str, Any] | None = None,
    ) -> None:
        self.id = uuid.uuid4().hex
        self.kind = kind
        self.status = "queued"
        self.done = 0
        self.total = total
        self.settings = settings or {}
        self.meta: dict[str, Any] = dict(meta or {})
        self.error: str | None = None
        self.error_status = 400  # of a synchronous request answered by this job
        self.result: Any = None
        self.partial: Any = None  # what the page may show before the end (Monte Carlo reports)
        self.started = time.time()
        self.finished: float | None = None
        self.future: Future[Any] | None = None
        self._work = work
        self._yielded = 0.0
        self._cancel = threading.Event()
        self.sanitize: Callable[[str], str] = str  # the board's: errors fit for the page

    # ------------------------------------------------------------------ inside the work
    def step(self, n: int = 1) -> None:
        """``n`` more steps done; :class:`JobCancelled` if the job was cancelled."""
        self.done = min(self.total, self.done + n) if self.total else self.done + n
        # Hand the interpreter to the request threads now and then: a worker busy in Python
        # gives it up only every switch interval (5 ms), and a request needs it many times, so
        # with steps of one episode a poll or a cancel took seconds.
        now = time.monotonic()
        if now - self._yielded > YIELD_EVERY:
            time.sleep(0)
            self._yielded = now
        self.check()

    def check(self) -> None:
        if self._cancel.is_set():
            raise JobCancelled(self.id)

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    # ------------------------------------------------------------------ outside
    def cancel(self) -> None:
        """Stop at the next step (a queued job never starts)."""
        self._cancel.set()
        if self.status == "queued":
            self._finish("cancelled")

    def _finish(self, status: str) -> None:
        self.status = status
        self.finished = time.time()

    def run(self) -> Any:
        if self._cancel.is_set():
            self._finish("cancelled")
            return None
        self.status = "running"
        try:
            result = self._work(self)
        except JobCancelled:
            self._finish("cancelled")
            return None
        except (ValueError, OSError) as exc:  # library and request errors name the input
            self.error = self.sanitize(str(exc))
            self.error_status = exc.status if isinstance(exc, WebError) else 400
            self._finish("error")
            return None
        except Exception:  # a bug: logged with its traceback, reported without internals
            _log.exception("job %s (%s) failed", self.id, self.kind)
            self.error = INTERNAL_ERROR
            self.error_status = 500
            self._finish("error")
            return None
        self.result = result
        self.done = self.total
        self._finish("done")
        return result

    def to_dict(self) -> dict[str, Any]:
        end = self.finished if self.finished is not None else time.time()
        return {
            "job": self.id,
            "kind": self.kind,
            "status": self.status,
            "done": self.done,
            "total": self.total,
            "elapsed": round(end - self.started, 3),
            "settings": self.settings,
            "error": self.error,
            **self.meta,
            "partial": self.partial if self.status != "done" else None,
            "result": self.result if self.status == "done" else None,
        }


class JobBoard:
    """The server's jobs: a worker pool per kind, the recent jobs by id.

    Parameters
    ----------
    workers : dict, optional
        Threads per kind (default :data:`WORKERS`).
    max_queued : int
        Most jobs of one kind queued or running.
    keep : dict, optional
        Finished jobs remembered per kind (default :data:`KEEP`).
    """

    def __init__(
        self,
        workers: dict[str, int] | None = None,
        max_queued: int = MAX_QUEUED,
        keep: dict[str, int] | None = None,
        sanitize: Callable[[str], str] = str,
    ) -> None:
        self._sanitize = sanitize
        self._pools = {
            kind: ThreadPoolExecutor(max_workers=n, thread_name_prefix=f"uavthreat-{kind}")
            for kind, n in (workers or WORKERS).items()
        }
        # places in each kind's queue for requests that wait for their job's answer
        self._places = {kind: anyio.Semaphore(max_queued) for kind in self._pools}
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._keep = keep or KEEP
        self._max_queued = max_queued
        self._lock = threading.Lock()

    async def run(
        self,
        job: Job,
        *,
        supersede: bool = False,
        left: Callable[[], Awaitable[Any]] | None = None,
    ) -> Any:
        """Queue ``job`` once its kind has a free place (waiting on the event loop, so a crowd
        of requests waits in line instead of being refused) and await its result.

        ``supersede`` as in :meth:`submit`. ``left`` returns once the client waiting for the
        answer has gone: the job is then cancelled (queued or running), since nobody reads it.
        """
        if left is None:
            async with self._places[job.kind]:
                self.submit(job, supersede=supersede, waiting=True)
                return await self.wait(job)

        async def watch() -> None:
            await left()
            job.cancel()

        watcher = asyncio.ensure_future(watch())  # a task, so the job's errors stay plain
        try:
            async with self._places[job.kind]:
                self.submit(job, supersede=supersede, waiting=True)
                return await self.wait(job)
        finally:
            watcher.cancel()

    def submit(self, job: Job, *, supersede: bool = False, waiting: bool = False) -> Job:
        """Queue ``job`` on its kind's workers; ``supersede`` cancels the kind's other jobs.
        A kind with :data:`MAX_QUEUED` jobs refuses more (503) unless the submitter holds a
        place (``waiting``, from :meth:`run`)."""
        pool = self._pools.get(job.kind)
        if pool is None:
            raise WebError(f"job kind {job.kind!r} is unknown.", 500)
        with self._lock:
            active = [
                j
                for j in self._jobs.values()
                if j.kind == job.kind and j.status in ("queued", "running")
            ]
            if supersede and not job.cancelled:  # a job its client left supersedes nothing
                for old in active:
                    old.cancel()
            elif len(active) >= self._max_queued and not waiting:
                raise WebError(
                    f"the server is busy: {len(active)} {job.kind} jobs are waiting or running; "
                    "try again when one has finished, or cancel one.",
                    503,
                )
            self._jobs[job.id] = job
            done = [k for k, j in self._jobs.items() if j.kind == job.kind and j.finished]
            for k in done[: max(0, len(done) - self._keep.get(job.kind, 16))]:
                del self._jobs[k]  # the oldest finished jobs of this kind
        job.sanitize = self._sanitize
        job.future = pool.submit(job.run)
        return job

    def counts(self) -> dict[str, int]:
        """Jobs queued or running, per kind."""
        with self._lock:
            out = dict.fromkeys(self._pools, 0)
            for j in self._jobs.values():
                if j.status in ("queued", "running"):
                    out[j.kind] += 1
        return out

    def get(self, job_id: str) -> Job:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            raise WebError(f"job {job_id!r} is unknown (finished long ago or never started).", 404)
        return job

    def cancel(self, job_id: str) -> Job:
        job = self.get(job_id)
        job.cancel()
        return job

    @staticmethod
    async def wait(job: Job) -> Any:
        """The result of ``job`` once it ends (awaited on the event loop, no thread held);
        a :class:`WebError` when it failed or was cancelled."""
        assert job.future is not None, "submit the job first"
        await asyncio.wrap_future(job.future)
        if job.status == "done":
            return job.result
        if job.status == "cancelled":
            raise WebError("the request was cancelled before it finished.", 409)
        raise WebError(job.error or "the job failed.", job.error_status)

    def shutdown(self) -> None:
        with self._lock:
            for job in self._jobs.values():
                job.cancel()
        for pool in self._pools.values():
            pool.shutdown(wait=False, cancel_futures=True)
