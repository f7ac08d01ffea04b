"""The clairvoyant ceiling of a task: how much better than the reference any policy could do.

The reference planner sees the belief (P(E), Eq. 1-2) only. The **clairvoyant planner** knows
each test episode's true threat field: which latent threats exist, and, where they move or a
scripted event redraws them, where they are at every step. It plans the safest walk of every
UAV on the true per-entry kill probabilities of every step, P(S|D) P(D|E) where a threat is
and P(S|D) P(D|~E) where none is, within the task's time limit (Eq. 8 run forward over time,
:func:`planners.time_expanded.plan_time_expanded`; staggered UAVs take off at their step), and
its success in the episode is P(>= k of m arrive) given that field.

**The same episodes.** :func:`ceiling_on_task` flies the reference on every test episode of the
task exactly as the protocol does (test map i, episode seeds from ``EPISODE_SEED_BASE + i``,
the task's simulation options) and records the simulator's true field after every step
(:func:`fly_recording_truth`). The clairvoyant is scored on that field: cells the reference
entered keep the presence it met, and only what it never met is drawn afresh, from an
independent stream (:func:`complete_truth`: unvisited cells of a lazy draw, the field after
the episode ended, moved on by the same motion model, and events due later). Presences are
independent of each other and of everything the reference observed, so the completed field
is a draw from the true prior and the pair (reference, ceiling) is scored on one latent world.
The simulator's detection and kill draws come from one stream shared with the lazy presence
draws, so another route consumes other numbers and "the same kill draws" do not exist for it;
instead the ceiling takes the exact success given the field (no coin noise). Under the latent
model of every v1 task (P(D|E) = P(S|D) = 1, P(D|~E) = 0) there are no coins given the field:
an entry kills surely or not at all.

**What it bounds.** Under the latent model the ceiling is a strict upper bound, episode by
episode: a UAV that arrives flew a walk of at most T - i L moves whose every entry met no
threat, so the number of arrivals of *any* policy (adaptive, teamed, seeing the truth or not)
is at most the number of UAVs for which such a walk exists, which is what the clairvoyant
counts (it searches a superset of the flyable walks: stays anywhere, no turn limit, no masked
moves, so under turn-limited kinematics the bound is looser). Every UAV flies its own safest
walk; on a true map that is right, since given the field the UAVs are independent and
P(>= k) grows with each one's survival (the §7 spreading helps only against the unknown). For
other kill models (q0 > 0 or q1 < 1, no v1 task) it is the best open-loop plan given the
field, a strong clairvoyant reference; we have not proved that no adaptive team beats its
P(>= k) there. A cell-triggered event the reference did not trigger is taken as never firing
(no v1 task has one). The UAVs' own sensor (``sensor_radius``, v2's ``partial-sensing``) and
map reports change only the belief, never the field: the clairvoyant plans on the same truth
with or without them, so the bound holds there unchanged.

The **headroom** is the ceiling minus the reference's P(>= k), per episode and averaged, with
a 95 % stratified-bootstrap interval (strata: the test maps). A task whose headroom is below
:data:`MATCH_ONLY_HEADROOM` is **match-only**: a learner can at best match the planner there.
"""

from __future__ import annotations

import os
import time
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planners.time_expanded import plan_time_expanded
from uavthreat.rlbench.runs import baseline_factory, eval_sim, run_header
from uavthreat.rlbench.scores import mean, stratified_bootstrap
from uavthreat.rlbench.suites import EPISODE_SEED_BASE, Suite, Task, test_maps
from uavthreat_env.evaluation import episode_seeds
from uavthreat_env.kernels import encode_neighbors
from uavthreat_env.scenario import Scenario
from uavthreat_env.sim import BatchSim
from uavthreat_env.sim_setup import motion_tables
from uavthreat_env.threats import move_threats

__all__ = [
    "MATCH_ONLY_HEADROOM",
    "CEILING_AGENT",
    "fly_recording_truth",
    "complete_truth",
    "clairvoyant_success",
    "ceiling_on_map",
    "ceiling_on_task",
    "ceiling_record",
    "is_match_only",
    "bound_kind",
    "ceiling_path",
    "task_ceiling_summary",
]

#: Headroom (ceiling - reference P(>= k)) below which a task is match-only.
MATCH_ONLY_HEADROOM = 0.02
#: The agent name of a ceiling record (``OUT/ceiling/TASK.json``).
CEILING_AGENT = "ceiling"


def is_match_only(headroom: float) -> bool:
    """Whether a task with this headroom only lets a learner match the planner (< 0.02)."""
    return bool(headroom < MATCH_ONLY_HEADROOM)


def _act(policy: Any, obs: dict[str, Any], agents: list[str]) -> dict[str, Any]:
    """The actions of ``agents`` as the protocol asks for them (a team policy or per UAV)."""

    def one(o: Any) -> Any:
        try:
            out = policy.predict(o, deterministic=True)
        except TypeError:
            out = policy.predict(o)
        return out[0] if isinstance(out, tuple) else out

    if getattr(policy, "team_policy", False):
        return one({a: obs[a] for a in agents})
    return {a: one(obs[a]) for a in agents}


def fly_recording_truth(
    env: Any, policy: Any, seed: int
) -> tuple[int, NDArray[np.int16], NDArray[np.int64]]:
    """Fly one episode of ``env`` (a ParallelEnv over a BatchSim) with ``seed``.

    Returns ``(arrivals, truth, map_ids)``: the UAVs that arrived, the simulator's true field
    ``(t_end + 1, n)`` after reset and after every step (threat units per cell, -1 not drawn
    yet) and the map of every state ``(t_end + 1,)``.
    """
    sim = env.sim
    obs, infos = env.reset(seed=int(seed))
    last = dict(infos)
    truth = [sim.truth[0].copy()]
    maps = [int(sim.map_id[0])]
    while env.agents:
        obs, _, _, _, infos = env.step(_act(policy, obs, list(env.agents)))
        last.update(infos)
        truth.append(sim.truth[0].copy())
        maps.append(int(sim.map_id[0]))
    arrivals = sum(bool(last[a]["reached"]) for a in env.possible_agents)
    return arrivals, np.stack(truth), np.asarray(maps, dtype=np.int64)


def _map_schedule(sim: BatchSim, maps: NDArray[np.int64]) -> NDArray[np.int64]:
    """The map of every state 0..T: the recorded ones, then the step-triggered events due
    after the episode ended (an event fires after the moves of its step)."""
    horizon = sim.max_cycles
    out = np.empty(horizon + 1, dtype=np.int64)
    k = min(len(maps), horizon + 1)
    out[:k] = maps[:k]
    t_end = k - 1
    for t in range(t_end + 1, horizon + 1):
        out[t] = out[t - 1]
        for e, ev in enumerate(sim.scenario.events):
            if ev.step is not None and ev.step == t and ev.step > t_end:
                out[t] = e + 1
    return out


def _xoshiro_state(rng: np.random.Generator) -> NDArray[np.uint64]:
    """A state for the kernels' generator (as BatchSim seeds its own)."""
    s = rng.integers(0, 2**63, size=4, dtype=np.int64).astype(np.uint64)
    return s * np.uint64(2) + np.uint64(1)


def _lazy_field(
    sim: BatchSim, truth: NDArray[np.int16], schedule: NDArray[np.int64], rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Static threats drawn on first entry: one latent value per (cell, run of maps in which
    its P(E) does not change); the value the episode drew where it drew one, else a fresh draw."""
    n = sim.grid.n_cells
    pocc = [m.p_occupied for m in sim.maps]
    gid = np.empty((len(schedule), n), dtype=np.int64)
    gid[0] = np.arange(n)
    group_p = [pocc[schedule[0]]]
    next_id = n
    for t in range(1, len(schedule)):
        gid[t] = gid[t - 1]
        old, new = schedule[t - 1], schedule[t]
        if new != old:  # fire_event forgets the cells whose P(E) changed: new latent values
            changed = np.flatnonzero(pocc[old] != pocc[new])
            gid[t, changed] = next_id + np.arange(changed.size)
            group_p.append(pocc[new][changed])
            next_id += changed.size
    values = np.full(next_id, -1, dtype=np.int64)
    for t in range(min(len(truth), len(schedule))):
        drawn = truth[t] >= 0
        values[gid[t, drawn]] = truth[t, drawn]
    p = np.concatenate(group_p)
    fresh = values < 0  # never met by the episode (a P(E) of 0 or 1 is never drawn: certain)
    values[fresh] = (rng.random(int(fresh.sum())) < p[fresh]).astype(np.int64)
    return values[gid] > 0


def _drawn_field(
    sim: BatchSim, truth: NDArray[np.int16], schedule: NDArray[np.int64], rng: np.random.Generator
) -> NDArray[np.bool_]:
    """A field drawn whole at reset (moving threats, reports, loss evidence): the recorded
    states, then moved on past the episode's end by the same motion model and events."""
    rows = [row > 0 for row in truth[: len(schedule)]]
    cur = truth[min(len(truth), len(schedule)) - 1].astype(np.int16).copy()
    speed = sim.threat_speed
    if speed > 0.0:
        nb_code, nb_delta = encode_neighbors(sim.grid)
        valid_nb, deg = motion_tables(nb_code, nb_delta, speed)
        scratch = np.zeros(cur.size, dtype=np.int16)
        rs = _xoshiro_state(rng)
    pocc = [m.p_occupied for m in sim.maps]
    for t in range(len(rows), len(schedule)):
        old, new = schedule[t - 1], schedule[t]
        if new != old:  # an event after the moves of step t redraws the cells that changed
            changed = np.flatnonzero(pocc[old] != pocc[new])
            cur[changed] = rng.random(changed.size) < pocc[new][changed]
        if speed > 0.0:  # then the threats move
            move_threats(np.ones(1, dtype=bool), cur[None, :], valid_nb, deg, speed, scratch, rs)
        rows.append(cur > 0)
    return np.stack(rows)


def complete_truth(
    sim: BatchSim, truth: NDArray[np.int16], maps: NDArray[np.int64], rng: np.random.Generator
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """The true field of every state 0..T of an episode from what it recorded (module doc).

    Returns ``(present (T + 1, n) bool, schedule (T + 1,) map ids)``; known patrol units count
    as present.
    """
    schedule = _map_schedule(sim, maps)
    if sim.lazy:
        present = _lazy_field(sim, truth, schedule, rng)
    else:
        present = _drawn_field(sim, truth, schedule, rng)
    for route in sim.scenario.patrols:
        r = np.asarray(route, dtype=np.int64)
        present[np.arange(len(schedule)), r[np.arange(len(schedule)) % len(r)]] = True
    return present, schedule


def _at_least(survival: list[float], k: int) -> float:
    """P(at least k of independent UAVs arrive), UAV i with probability ``survival[i]``."""
    dist = np.zeros(len(survival) + 1)
    dist[0] = 1.0
    for s in survival:
        dist[1:] = dist[1:] * (1.0 - s) + dist[:-1] * s
        dist[0] *= 1.0 - s
    return float(min(1.0, dist[k:].sum()))


def clairvoyant_success(
    sim: BatchSim, present: NDArray[np.bool_], schedule: NDArray[np.int64], k: int
) -> float:
    """P(>= k arrive) of the clairvoyant team on a known field: every UAV flies its safest
    walk on the true kill probabilities of every state, within the time limit from its
    take-off step (UAV i at ``i * launch_interval``)."""
    q1 = np.stack([m.p_kill_if_threat for m in sim.maps])[schedule]  # (T + 1, n)
    q0 = np.stack([m.p_kill_if_clear for m in sim.maps])[schedule]
    q = np.where(present, q1, q0)
    survival: list[float] = []
    for i in range(sim.n_uavs):
        start = i * sim.launch_interval
        if i and start == (i - 1) * sim.launch_interval:
            survival.append(survival[-1])  # same take-off step: the same walk
            continue
        walk = plan_time_expanded(sim.grid, q, sim.origin, sim.target, sim.max_cycles, start=start)
        survival.append(walk.survival)
    return _at_least(survival, k)


def bound_kind(scenario: Scenario) -> str:
    """``"upper bound"`` when every map of the scenario has the latent kill model (the
    ceiling then bounds every policy), else ``"clairvoyant reference"`` (module doc)."""
    maps = [scenario.risk] + [e.risk for e in scenario.events]
    return "upper bound" if all(m.model == "latent" for m in maps) else "clairvoyant reference"


def ceiling_on_map(
    scenario: Scenario, config: Any, policy: Any, seeds: NDArray[np.integer], k: int
) -> tuple[list[float], list[float]]:
    """``(reference, ceiling)`` success of every episode seed on one map: the policy's
    (1 if >= k arrived, else 0) and the clairvoyant's P(>= k) on the same field."""
    from uavthreat_env import parallel_env

    env = parallel_env(scenario=scenario, config=config)
    refs, ceils = [], []
    try:
        for seed in seeds:
            arrivals, truth, maps = fly_recording_truth(env, policy, int(seed))
            # the fresh draws: an independent stream per episode, fixed by its seed
            rng = np.random.default_rng([int(seed), 0xCE11])
            present, schedule = complete_truth(env.sim, truth, maps, rng)
            refs.append(float(arrivals >= k))
            ceils.append(clairvoyant_success(env.sim, present, schedule, k))
    finally:
        env.close()
    return refs, ceils


def _interval(rows: list[list[float]]) -> dict[str, Any]:
    m, ci = stratified_bootstrap(rows, mean)
    return {"mean": m, "ci": [ci[0], ci[1]]}


def ceiling_on_task(task: Task, episodes_per_map: int | None = None) -> dict[str, Any]:
    """The reference and the clairvoyant ceiling on the test episodes of ``task`` (module doc).

    ``episodes_per_map`` flies only the first episodes of each test map (default all of
    them, as the protocol). Returns ``k``, ``episodes``, ``reference``, ``ceiling`` and
    ``headroom`` (each ``{"mean", "ci"}``, 95 % stratified bootstrap over the test maps),
    ``match_only``, ``bound``, ``violations`` (episodes where the reference beat the ceiling:
    0 under the latent model, or the code is wrong) and the per-episode values.
    """
    n_eps = task.episodes_per_map if episodes_per_map is None else episodes_per_map
    if type(n_eps) is not int or not 1 <= n_eps <= task.episodes_per_map:
        raise ValueError(
            f"episodes_per_map={episodes_per_map!r}: give an int from 1 to "
            f"{task.episodes_per_map}, the test episodes per map of task {task.name!r}."
        )
    k = task.success_k
    make = baseline_factory("reference", 0)
    config = eval_sim(task, "grid")
    ref_rows, ceil_rows, bounds = [], [], set()
    for i, (_, sc) in enumerate(test_maps(task)):
        policy = make(i, sc)
        if hasattr(policy, "reset"):  # as evaluate_on_task: once per test map
            policy.reset()
        # the protocol's episode seeds of test map i (evaluate_policy's), the first n_eps
        seeds = episode_seeds(EPISODE_SEED_BASE + i, task.episodes_per_map)[:n_eps]
        refs, ceils = ceiling_on_map(sc, config, policy, seeds, k)
        ref_rows.append(refs)
        ceil_rows.append(ceils)
        bounds.add(bound_kind(sc))
    head_rows = [
        [c - r for c, r in zip(cr, rr, strict=True)]
        for cr, rr in zip(ceil_rows, ref_rows, strict=True)
    ]
    head = _interval(head_rows)
    return {
        "k": k,
        "episodes": sum(len(r) for r in ref_rows),
        "reference": _interval(ref_rows),
        "ceiling": _interval(ceil_rows),
        "headroom": head,
        "match_only": is_match_only(head["mean"]),
        "bound": "upper bound" if bounds == {"upper bound"} else "clairvoyant reference",
        "violations": int(sum(h < -1e-12 for row in head_rows for h in row)),
        "per_episode": {"reference": ref_rows, "ceiling": ceil_rows},
    }


def ceiling_record(suite: Suite, task: Task) -> dict[str, Any]:
    """The ceiling of ``task`` as a run record (``OUT/ceiling/TASK.json``)."""
    t0 = time.perf_counter()
    scores = ceiling_on_task(task)
    return {
        **run_header(suite, task, CEILING_AGENT, 0),
        **scores,
        "eval_seconds": round(time.perf_counter() - t0, 3),
    }


def ceiling_path(out: str | os.PathLike, task: str) -> FilePath:
    """``OUT/ceiling/TASK.json``: the ceiling record of a task."""
    return FilePath(out) / "ceiling" / f"{task}.json"


def task_ceiling_summary(record: dict[str, Any]) -> dict[str, Any]:
    """The entry of a task in ``results.json``'s ``tasks``: ``reference``, ``ceiling`` and
    ``headroom`` (P(>= k), each ``{"mean", "ci"}``), ``ceiling_normalised`` (ceiling /
    reference, the scale of the normalised scores), ``match_only``, ``bound``, ``episodes``."""
    ref = float(record["reference"]["mean"])
    return {
        "reference": record["reference"],
        "ceiling": record["ceiling"],
        "headroom": record["headroom"],
        "ceiling_normalised": float(record["ceiling"]["mean"]) / ref if ref > 0 else None,
        "match_only": bool(record["match_only"]),
        "bound": record["bound"],
        "episodes": int(record["episodes"]),
    }
