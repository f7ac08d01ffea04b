"""Replay: fly one simulated episode of the mission and record what really happened.

The episode runs on the PettingZoo ParallelEnv (``uavthreat_env.parallel_env``, one
:class:`~uavthreat_env.sim.BatchSim` episode) with ``show_truth=True`` so the true threats can
be drawn. The pilot is :class:`baselines.ReferencePolicy` (the Bellman-Ford planner, which
replans when a report or scripted event changes the belief) or an RL model trained with
``uavthreat train`` (``baselines.agents.load_agent`` and ``agent_policy``, imported only when a
model is asked for). Every step records the simulator's state: UAV cells, who is flying,
arrived or neutralised, the belief P(S) when it changed, the cells holding a threat when they
changed, and the reference's plans when it replanned. Nothing is interpolated.
"""

from __future__ import annotations

import time
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines import ReferencePolicy
from uavthreat.web.mission import MAX_UAVS, Mission, WebError, mission_scenario, safe_path
from uavthreat_env.validation import check_choice, check_int, check_real, check_seed

__all__ = ["simulate", "MAX_STEPS", "BELIEF_BUDGET", "load_model_policy"]

#: Longest replay [steps]; longer episodes are cut (``summary.cut``).
MAX_STEPS = 5000
#: Most belief values sent per replay (frames x cells): with a report every step on a large
#: map the full belief of every frame would be hundreds of MB; later changes are only flagged.
BELIEF_BUDGET = 5_000_000


def load_model_policy(root: FilePath, model_path: object, seed: int | None):
    """``(policy, env_kwargs)`` of an RL model trained with ``uavthreat train``."""
    path = safe_path(root, model_path)
    if not path.exists():
        raise WebError(f"model {model_path!r} is not in the server's directory.", 404)
    try:
        from baselines.agents import agent_policy, load_agent  # heavy (torch): only when asked
    except ImportError as exc:
        raise WebError(
            f"an RL pilot needs the 'rl' extra, which is not installed here ({exc.name or exc} "
            "is missing): install it with pip install -c constraints.txt -e '.[rl]', or fly the "
            "reference policy."
        ) from None
    model, config = load_agent(path)
    kwargs = dict(config.env_kwargs())
    kwargs.pop("n_uavs", None)
    return agent_policy(model, config, deterministic=True, seed=seed), kwargs


def _check_pilot(obj: object) -> dict[str, Any]:
    if obj is None:
        obj = {}
    if not isinstance(obj, dict):
        raise WebError("pilot must be an object {'kind': 'reference' | 'model', ...}.")
    kind = check_choice(
        "pilot kind", obj.get("kind", "reference"), ("reference", "model"), WebError
    )
    out: dict[str, Any] = {"kind": kind}
    if kind == "reference":
        out["strategy"] = obj.get("strategy", "sequential-penalty")  # ReferencePolicy checks it
        out["penalty"] = check_real(
            "pilot penalty", obj.get("penalty", 1.0), 0.0, 1e6, error=WebError
        )
        out["c"] = check_real("pilot c", obj.get("c", 0.0), 0.0, 100.0, error=WebError)
    else:
        out["model"] = obj.get("model")
    return out


def _cells(mask: np.ndarray) -> list[int]:
    return np.flatnonzero(mask).tolist()


def simulate(mission: Mission, request: dict[str, Any], root: FilePath) -> dict[str, Any]:
    """Fly one episode; ``request`` has ``n_uavs``, ``seed``, ``pilot``, ``threat_speed``,
    ``report_every`` and ``max_steps`` (docs/web.md). Returns the recorded frames."""
    import uavthreat_env

    m = check_int("n_uavs", request.get("n_uavs", 1), 1, MAX_UAVS, error=WebError)
    seed = check_seed("seed", request.get("seed", 0), error=WebError)
    max_steps = check_int(
        "max_steps", request.get("max_steps", MAX_STEPS), 1, MAX_STEPS, error=WebError
    )
    pilot = _check_pilot(request.get("pilot"))
    if pilot["kind"] == "reference":
        policy: Any = ReferencePolicy(pilot["strategy"], pilot["penalty"], pilot["c"])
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
    sc = mission_scenario(mission, root, n_uavs=m)
    t0 = time.perf_counter()
    env = uavthreat_env.parallel_env(scenario=sc, n_uavs=m, show_truth=True, **env_kw)
    sim = env.sim
    obs, _ = env.reset(seed=seed)
    frames: list[dict[str, Any]] = []
    last_belief = None
    last_threats: list[int] | None = None
    last_plans: dict[int, list[int]] = {}
    sent = [0]  # belief values sent so far
    names = env.possible_agents

    def record(report: bool) -> None:
        nonlocal last_belief, last_threats
        frame: dict[str, Any] = {
            "t": int(sim.t[0]),
            "positions": sim.position[0].tolist(),
            "active": sim.active[0].tolist(),
            "arrived": sim.arrived[0].tolist(),
            "neutralised": sim.neutralised[0].tolist(),
            "detected": sim.detected[0].tolist(),
            "exposure": np.round(sim.exposure[0], 6).tolist(),
            "report": bool(report),
        }
        belief = np.asarray(sim.belief_p_kill_of(0), dtype=np.float64)
        if last_belief is None or not np.array_equal(belief, last_belief):
            sent[0] += belief.size
            if sent[0] <= BELIEF_BUDGET:
                frame["belief"] = np.round(belief, 6).tolist()
            else:
                frame["belief_changed"] = True
            last_belief = belief.copy()
        threats = _cells(sim.true_threats(0) > 0)
        if threats != last_threats:
            frame["threats"] = threats
            last_threats = threats
        frames.append(frame)

    def decided(actions: dict) -> None:
        # the pilot's decision in the state of the last frame: its move and (reference) plans
        frame = frames[-1]
        frame["actions"] = {str(names.index(a)): int(x) for a, x in actions.items()}
        plans = getattr(policy, "paths", None)
        if isinstance(plans, dict):
            now = {names.index(a): np.asarray(p).tolist() for a, p in plans.items()}
            changed = {u: p for u, p in now.items() if last_plans.get(u) != p}
            if changed:
                frame["plans"] = {str(u): p for u, p in changed.items()}
                last_plans.update(changed)

    record(bool(sim.map_id[0] != 0))
    cut = False
    while env.agents:
        if len(frames) > max_steps:
            cut = True
            break
        # the step's observations include the UAVs that just finished: only the flying act
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        decided(actions)
        obs, _, _, _, infos = env.step(actions)
        record(any(bool(info.get("report")) for info in infos.values()))
    env.close()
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
            "belief_truncated": sent[0] > BELIEF_BUDGET,
            "ms": round(1000.0 * (time.perf_counter() - t0), 1),
        },
    }
