"""The server's warm-up: compile (or load from numba's cache) every kernel the page uses.

The planners, the exact evaluator and the simulator are numba kernels, compiled on first use
for each type signature (tens of seconds without a cache, a few with one). :class:`WarmUp`
runs the page's own code paths on tiny missions in a background thread as the server starts:
missions parsed from JSON as requests are, each strategy with refined curves on square
(8- and 4-connected) and hex grids, the penalty sweep, Monte Carlo inside a job, replays with
reports, moving threats and a scripted event, the observations an RL pilot reads, and a
report. The page shows its progress; once it says "ready", no request waits for a compile.
At the end the objects the warm-up leaves (numba's types and caches) are frozen out of the
cyclic garbage collector, whose full collections would otherwise walk them and stall requests.
"""

from __future__ import annotations

import gc
import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

from uavthreat.web.jobs import Job
from uavthreat.web.mission import Mission, mission_from_scenario, mission_json, parse_mission
from uavthreat_env.scenarios import make_scenario

__all__ = ["WarmUp"]

_log = logging.getLogger("uavthreat.web")
_TEAM = {"n_uavs": 3, "c": 0.1, "penalty": 1.0, "k": 2, "r_min": 0.2, "strategy": "all"}


def _mission(name: str, **params: Any) -> Mission:
    source = {"scenario": name, "params": params}
    # through JSON as a request: the same array types reach the kernels
    return parse_mission(mission_json(mission_from_scenario(make_scenario(name, **params), source)))


def _steps(root: FilePath) -> list[tuple[str, Callable[[], Any]]]:
    from uavthreat.web.export import export_html
    from uavthreat.web.plans import evaluate_monte_carlo, plan_strategies
    from uavthreat.web.replay import simulate

    def plans(mission: Mission, **team: Any) -> None:
        plan_strategies(mission, {**_TEAM, **team})

    def monte_carlo() -> None:
        tiny = _mission("tiny")
        paths = plan_strategies(tiny, {**_TEAM, "strategy": "same"})["plans"]["same"]["paths"]
        job = Job("montecarlo", lambda job: None, total=10**9)
        for model in ("latent", "independent"):
            evaluate_monte_carlo(
                tiny, paths, {"episodes": 200, "seed": 0, "chunk_size": 64}, model, job
            )

    def replays() -> None:
        tiny = _mission("tiny")
        for extra in ({}, {"report_every": 2}, {"threat_speed": 0.5}):
            simulate(tiny, {"n_uavs": 2, "seed": 0, "max_steps": 40, **extra}, root)
        simulate(_mission("paper-dynamic"), {"n_uavs": 2, "seed": 0}, root)

    def observations() -> None:
        import numpy as np

        import uavthreat_env

        for observation in ("local", "egocentric", "grid"):
            env = uavthreat_env.parallel_env(scenario="tiny", n_uavs=2, observation=observation)
            obs, _ = env.reset(seed=0)
            rng = np.random.default_rng(0)
            for _ in range(3):
                if not env.agents:
                    break
                env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
            env.close()

    def report() -> None:
        tiny = _mission("tiny")
        export_html(tiny, plan_strategies(tiny, {**_TEAM, "strategy": "same"}))

    return [
        # first what an edit needs (the page's default plan), then the slower strategies: on
        # the §8 map, where optimize's local search reaches its avoiding-path kernel
        ("the page's plan", lambda: plans(_mission("paper"), strategy="sequential-penalty")),
        ("plans on a square map", lambda: plans(_mission("paper"))),
        ("the penalty sweep", lambda: plans(_mission("tiny"), penalty=None, k=1)),
        ("plans on a hex map", lambda: plans(_mission("random-areas", rows=6, cols=7, grid="hex"))),
        (
            "plans on a 4-connected map",
            lambda: plans(_mission("random-areas", rows=6, cols=7, grid="square4")),
        ),
        ("Monte Carlo", monte_carlo),
        ("replays", replays),
        ("RL observations", observations),
        ("the report", report),
    ]


class WarmUp:
    """The warm-up thread and its state (``state``: ``running``, ``ready`` or ``failed``)."""

    def __init__(self, root: FilePath) -> None:
        self._root = root
        self.state = "running"
        self.step = ""
        self.done = 0
        self.total = 0
        self.error: str | None = None
        self._t0 = time.monotonic()
        self._elapsed: float | None = None
        self._thread = threading.Thread(target=self._run, name="uavthreat-warmup", daemon=True)

    def start(self) -> WarmUp:
        self._thread.start()
        return self

    def join(self, timeout: float | None = None) -> bool:
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        try:
            steps = _steps(self._root)
            self.total = len(steps)
            for name, run in steps:
                self.step = name
                run()
                self.done += 1
            # numba's types and caches, and the modules now loaded (some 180,000 objects), stay
            # for the server's life: out of the cyclic collector's sight, its full collections
            # no longer walk them (140 ms each, and close to a second on a busy machine, with
            # every request waiting)
            gc.collect()
            gc.freeze()
            self.state = "ready"
        except Exception as exc:  # the page still works, requests just compile on first use
            _log.exception("warm-up failed at %s", self.step)
            self.error = f"{type(exc).__name__} while warming up {self.step}"
            self.state = "failed"
        finally:
            self._elapsed = time.monotonic() - self._t0

    def status(self) -> dict[str, Any]:
        elapsed = self._elapsed if self._elapsed is not None else time.monotonic() - self._t0
        return {
            "state": self.state,
            "step": self.step,
            "done": self.done,
            "total": self.total,
            "elapsed": round(elapsed, 2),
            "error": self.error,
        }
