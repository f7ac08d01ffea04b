"""Replay: fly one simulated episode of the mission and record what really happened.

The episode runs on the PettingZoo ParallelEnv (``uavthreat_env.parallel_env``, one
:class:`~uavthreat_env.sim.BatchSim` episode) with ``show_truth=True`` so the true threats can
be drawn. The pilot is :class:`baselines.ReferencePolicy` (the Bellman-Ford planner, which
replans when a report or scripted event changes the belief) or an RL model trained with
``uavthreat train`` (``baselines.agents.load_agent`` and ``agent_policy``, imported only when a
model is asked for; without the ``rl`` extra the request gets a 400 naming it). Every step
records the simulator's state: UAV cells, who is flying, arrived or neutralised, and the
reference's plans when it replanned. Nothing is interpolated.

The belief P(S) and the cells holding a true threat are sent when they change, as the whole
map or as the changed cells (whichever is shorter). On a large map with reports or moving
threats they change every step, so at most :data:`BELIEF_BUDGET` belief values and
:data:`THREAT_BUDGET` threat cells are sent per replay: the recorded states are thinned to
every 2nd, 4th, ... change (:class:`_Keyframes`), evenly over the whole episode, and the
frames in between are flagged (``belief_changed``, ``threats_changed``). The first frame and
the frames of scripted events are always sent.
"""

from __future__ import annotations

import time
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines import ReferencePolicy
from planners import NoPathError, plan_path
from uavthreat.web.jobs import Job
from uavthreat.web.mission import (
    MAX_UAVS,
    Mission,
    WebError,
    check_keys,
    check_seed,
    mission_scenario,
    safe_path,
)
from uavthreat.web.provenance import mission_hash
from uavthreat_env.validation import check_choice, check_int, check_real

__all__ = [
    "simulate",
    "SIMULATE_KEYS",
    "PILOT_KEYS",
    "MAX_STEPS",
    "BELIEF_BUDGET",
    "THREAT_BUDGET",
    "STATE_MEMORY",
    "load_model_policy",
]

#: Longest replay [steps]; longer episodes are cut (``summary.cut``).
MAX_STEPS = 5000
#: Most belief numbers sent per replay (map values, or changed cells and their values).
BELIEF_BUDGET = 5_000_000
#: Most threat cells sent per replay.
THREAT_BUDGET = 2_000_000
#: Memory for the recorded states of one replay [bytes] (the thinning also keeps this).
STATE_MEMORY = 128 * 2**20


def _rl_extra_missing() -> str | None:
    """The module of the ``rl`` extra that cannot be imported here, or ``None``."""
    import importlib.util

    for name in ("torch", "stable_baselines3"):
        try:
            if importlib.util.find_spec(name) is None:
                return name
        except ImportError:
            return name
    return None


def load_model_policy(root: FilePath, model_path: object, seed: int | None):
    """``(policy, env_kwargs)`` of an RL model trained with ``uavthreat train``."""
    path = safe_path(root, model_path)
    if not path.exists():
        raise WebError(f"model {model_path!r} is not in the server's directory.", 404)
    missing = _rl_extra_missing()
    try:
        if missing is not None:
            raise ModuleNotFoundError(name=missing)
        from baselines.agents import agent_policy, load_agent  # heavy (torch): only when asked

        model, config = load_agent(path)
    except ImportError as exc:
        raise WebError(
            f"an RL pilot needs the 'rl' extra, which is not installed here ({exc.name or exc} "
            "is missing): install it with pip install -c constraints.txt -e '.[rl]', or fly the "
            "reference policy."
        ) from None
    kwargs = dict(config.env_kwargs())
    kwargs.pop("n_uavs", None)
    return agent_policy(model, config, deterministic=True, seed=seed), kwargs


#: Keys of a ``/api/simulate`` request.
SIMULATE_KEYS = (
    "mission",
    "n_uavs",
    "seed",
    "pilot",
    "report_every",
    "threat_speed",
    "max_steps",
    "background",
)
#: Keys of a pilot object, by its kind.
PILOT_KEYS = {
    "reference": ("kind", "strategy", "penalty", "c", "k"),
    "model": ("kind", "model"),
}


def _check_pilot(obj: object, n_uavs: int) -> dict[str, Any]:
    """The pilot of a replay of ``n_uavs`` UAVs, with its defaults."""
    if obj is None:
        obj = {}
    if not isinstance(obj, dict):
        raise WebError("pilot must be an object {'kind': 'reference' | 'model', ...}.")
    kind = check_choice(
        "pilot kind", obj.get("kind", "reference"), ("reference", "model"), WebError
    )
    check_keys(obj, PILOT_KEYS[kind], "pilot")
    out: dict[str, Any] = {"kind": kind}
    if kind == "reference":
        out["strategy"] = obj.get("strategy", "sequential-penalty")  # ReferencePolicy checks it
        out["penalty"] = check_real(
            "pilot penalty", obj.get("penalty", 1.0), 0.0, 1e6, error=WebError
        )
        out["c"] = check_real("pilot c", obj.get("c", 0.0), 0.0, 100.0, error=WebError)
        if out["strategy"] == "optimize":  # §9: the team that maximises P(at least k arrive)
            out["k"] = check_int(
                "pilot k",
                obj.get("k", 1),
                1,
                n_uavs,
                hint=f"give 1..n_uavs={n_uavs}",
                error=WebError,
            )
        elif "k" in obj:
            raise WebError(
                f"pilot k={obj['k']!r} applies to strategy 'optimize' only, not "
                f"{out['strategy']!r}: leave it out or fly 'optimize'."
            )
    else:
        out["model"] = obj.get("model")
    return out


class _Keyframes:
    """States recorded at the frames where they changed, thinned to a budget of numbers sent.

    A state is kept if its frame index is a multiple of ``stride`` (or it is pinned); when
    the kept states would cost more than ``budget`` numbers to send, or more than
    ``max_items`` states would be held in memory, ``stride`` doubles and the states off it are
    dropped. Costs: the whole state (``full``) or its difference from the previous kept state
    (``diff``), whichever is less.
    """

    def __init__(self, budget: int, max_items: int, full, diff) -> None:
        self.budget = budget
        self.max_items = max(2, max_items)
        self._full, self._diff = full, diff
        self.items: list[tuple[int, np.ndarray, bool]] = []  # (frame, state, pinned)
        self.changed: list[int] = []  # every frame where the state changed
        self.stride = 1
        self._cost = 0

    def _price(self, prev: np.ndarray | None, state: np.ndarray) -> int:
        return (
            self._full(state) if prev is None else min(self._full(state), self._diff(prev, state))
        )

    def add(self, frame: int, state: np.ndarray, pinned: bool = False) -> None:
        self.changed.append(frame)
        if not pinned and frame % self.stride:
            return
        prev = self.items[-1][1] if self.items else None
        self.items.append((frame, state, pinned))
        self._cost += self._price(prev, state)
        while (
            self._cost > self.budget or len(self.items) > self.max_items
        ) and self.stride < 1 << 30:
            self.stride *= 2
            self.items = [it for it in self.items if it[2] or it[0] % self.stride == 0]
            self._cost, prev = 0, None
            for _, s, _ in self.items:
                self._cost += self._price(prev, s)
                prev = s
            if all(pinned for _, _, pinned in self.items):
                break

    @property
    def thinned(self) -> bool:
        return len(self.items) < len(self.changed)


def _belief_diff(a: np.ndarray, b: np.ndarray) -> int:
    return 2 * int(np.count_nonzero(a != b))


def _threat_diff(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.count_nonzero(a != b))


def _write_beliefs(frames: list[dict[str, Any]], kept: _Keyframes) -> None:
    sent = {f for f, _, _ in kept.items}
    prev = None
    for frame, state, _ in kept.items:
        if prev is not None and _belief_diff(prev, state) < state.size:
            cells = np.flatnonzero(prev != state)
            frames[frame]["belief_changes"] = {
                "cells": cells.tolist(),
                "values": state[cells].tolist(),
            }
        else:
            frames[frame]["belief"] = state.tolist()
        prev = state
    for frame in kept.changed:
        if frame not in sent:
            frames[frame]["belief_changed"] = True


def _write_threats(frames: list[dict[str, Any]], kept: _Keyframes) -> None:
    sent = {f for f, _, _ in kept.items}
    prev = None
    for frame, state, _ in kept.items:
        if prev is not None and _threat_diff(prev, state) < int(state.sum()):
            frames[frame]["threat_changes"] = {
                "add": np.flatnonzero(state & ~prev).tolist(),
                "remove": np.flatnonzero(prev & ~state).tolist(),
            }
        else:
            frames[frame]["threats"] = np.flatnonzero(state).tolist()
        prev = state
    for frame in kept.changed:
        if frame not in sent:
            frames[frame]["threats_changed"] = True


def _request_env(request: dict[str, Any], root: FilePath, seed: int, n_uavs: int):
    """``(pilot settings, policy, env kwargs)`` of a replay request."""
    pilot = _check_pilot(request.get("pilot"), n_uavs)
    if pilot["kind"] == "reference":
        policy: Any = ReferencePolicy(
            pilot["strategy"], pilot["penalty"], pilot["c"], k=pilot.get("k", 1)
        )
        env_kw: dict[str, Any] = {"observation": "grid"}  # the planner reads the belief map
    else:  # the model's own evaluation settings (observation, rewards, time limit)
        policy, env_kw = load_model_policy(root, pilot["model"], seed)
    if request.get("threat_speed") is not None:
        env_kw["threat_speed"] = check_real(
            "threat_speed", request["threat_speed"], 0.0, 1.0, error=WebError
        )
    if request.get("report_every") is not None:
        env_kw["report_every"] = check_int(
            "report_every", request["report_every"], 1, 100_000, error=WebError
        )
    return pilot, policy, env_kw


def _check_reachable(mission: Mission) -> None:
    """Refuse a mission whose target cells of P(S) = 1 cut off, with the message of
    ``/api/plan``: the reference pilot would otherwise plan through those cells on purpose
    (it caps P(S) below 1 when a report in flight cuts every route) and hover at the origin."""
    try:
        plan_path(mission.risk(), mission.origin, mission.target)
    except NoPathError as exc:
        raise WebError(str(exc)) from None


def simulate(
    mission: Mission,
    request: dict[str, Any],
    root: FilePath,
    job: Job | None = None,
    digest: str | None = None,
) -> dict[str, Any]:
    """Fly one episode; ``request`` has ``n_uavs``, ``seed``, ``pilot``, ``threat_speed``,
    ``report_every`` and ``max_steps`` (docs/web.md). Returns the recorded frames. Inside a
    ``job``, each step is a step of the job (a cancel stops the flight)."""
    import uavthreat_env

    m = check_int("n_uavs", request.get("n_uavs", 1), 1, MAX_UAVS, error=WebError)
    seed = check_seed(request.get("seed", 0))
    max_steps = check_int(
        "max_steps", request.get("max_steps", MAX_STEPS), 1, MAX_STEPS, error=WebError
    )
    _check_reachable(mission)  # before an RL pilot's model is loaded
    pilot, policy, env_kw = _request_env(request, root, seed, m)
    sc = mission_scenario(mission, root, n_uavs=m)
    t0 = time.perf_counter()
    env = uavthreat_env.parallel_env(scenario=sc, n_uavs=m, show_truth=True, **env_kw)
    sim = env.sim
    obs, _ = env.reset(seed=seed)
    if job is not None:
        job.total = max_steps
    frames: list[dict[str, Any]] = []
    n = mission.grid.n_cells
    beliefs = _Keyframes(BELIEF_BUDGET, STATE_MEMORY // (8 * n), lambda s: s.size, _belief_diff)
    threats = _Keyframes(THREAT_BUDGET, STATE_MEMORY // n, lambda s: int(s.sum()), _threat_diff)
    last: dict[str, Any] = {"belief": None, "threats": None, "plans": {}}
    names = env.possible_agents

    def record(report: bool, event: bool) -> None:
        frames.append(
            {
                "t": int(sim.t[0]),
                "positions": sim.position[0].tolist(),
                "active": sim.active[0].tolist(),
                "arrived": sim.arrived[0].tolist(),
                "neutralised": sim.neutralised[0].tolist(),
                "detected": sim.detected[0].tolist(),
                "exposure": np.round(sim.exposure[0], 6).tolist(),
                "report": bool(report),
            }
        )
        index = len(frames) - 1
        # rounded as sent: a change below 1e-6 is no change on the page
        belief = np.round(np.asarray(sim.belief_p_kill_of(0), dtype=np.float64), 6)
        if last["belief"] is None or not np.array_equal(belief, last["belief"]):
            beliefs.add(index, belief, pinned=index == 0 or event)
            last["belief"] = belief
        now = np.asarray(sim.true_threats(0) > 0)
        if last["threats"] is None or not np.array_equal(now, last["threats"]):
            threats.add(index, now.copy(), pinned=index == 0 or event)
            last["threats"] = now

    def decided(actions: dict) -> None:
        # the pilot's decision in the state of the last frame: its move and (reference) plans
        frame = frames[-1]
        frame["actions"] = {str(names.index(a)): int(x) for a, x in actions.items()}
        plans = getattr(policy, "paths", None)
        if isinstance(plans, dict):
            now = {names.index(a): np.asarray(p).tolist() for a, p in plans.items()}
            changed = {u: p for u, p in now.items() if last["plans"].get(u) != p}
            if changed:
                frame["plans"] = {str(u): p for u, p in changed.items()}
                last["plans"].update(changed)

    map_id = int(sim.map_id[0])
    record(map_id != 0, map_id != 0)
    cut = False
    while env.agents:
        if len(frames) > max_steps:
            cut = True
            break
        # the step's observations include the UAVs that just finished: only the flying act
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        decided(actions)
        obs, _, _, _, infos = env.step(actions)
        event = int(sim.map_id[0]) != map_id  # a scripted event replaced the map
        map_id = int(sim.map_id[0])
        record(event or any(bool(info.get("report")) for info in infos.values()), event)
        if job is not None:
            job.step()
    env.close()
    _write_beliefs(frames, beliefs)
    _write_threats(frames, threats)
    replans = getattr(policy, "replans", [])
    return {
        "frames": frames,
        "summary": {
            "steps": len(frames) - 1,
            "arrived": int(sim.arrived[0].sum()),
            "neutralised": int(sim.neutralised[0].sum()),
            "n_uavs": m,
            "seed": seed,
            "pilot": pilot,
            "replans": len(replans),
            "events": len(sc.events),
            "cut": cut,
            "belief_truncated": beliefs.thinned,
            "belief_stride": beliefs.stride,
            "threats_truncated": threats.thinned,
            "mission_hash": digest or mission_hash(mission),
            "ms": round(1000.0 * (time.perf_counter() - t0), 1),
        },
    }
