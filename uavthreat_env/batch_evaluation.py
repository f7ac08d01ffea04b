"""Policy play on the batched simulator: many episodes of one map stepped together.

:func:`evaluate_policy_batched` is the counterpart of :func:`uavthreat_env.evaluation.
evaluate_policy` for policies that act on a batch (the :class:`BatchPolicy` protocol,
``act_batch(observations, masks) -> actions``): the episodes of one map are stepped together on
one :class:`~uavthreat_env.sim.BatchSim`, the observations of every flying UAV of every episode
are built in one call (:class:`~uavthreat_env.observations.ObservationBuilder`), and the policy
is asked once per step for all of them. There is no per-episode Python, so 10,000 episodes of a
30 x 30 map take seconds where the PettingZoo path takes minutes.

The same mission model and the same counts as :func:`evaluate_policy` (the flight time of a UAV
is the steps it was in the environment's ``env.agents``, waiting to launch included, a UAV lost
at the origin excluded; the exposure is the simulator's). Episodes are seeded as there: the seeds
``numpy.random.SeedSequence(seed).generate_state(episodes)``; the episodes are flown in batches
of ``batch_size`` and a batch is seeded with the seed of its first episode. So with
``batch_size=1`` every episode is the episode :func:`evaluate_policy` flies with the same
``seed`` (the same draws: a deterministic policy gives the same report); with larger batches
the episodes share a stream of draws and are other samples of the same distribution.

A :class:`BatchPolicy` gets the observations of the flying UAVs only, as ``(N, *obs)`` float32
with the ``(N, A)`` bool action masks, and returns ``(N,)`` integer actions. A policy with a
``predict`` method only (a planner, a user's object) is flown by :func:`evaluate_policy`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from .config import SimConfig
from .evaluation import DEFAULT_MEMORY_BUDGET, chunk_for_budget, episode_seeds
from .observations import ObservationBuilder
from .report import EvaluationError, MissionReport
from .scenario import Scenario
from .sim import BatchSim, resolve_scenario
from .validation import check_int

__all__ = [
    "BatchPolicy",
    "has_batch_actions",
    "evaluate_policy_batched",
    "OBSERVATION_BUDGET",
]

#: Bytes of observations one batch may build per step (64 MiB): a 30 x 30 ``grid`` image is
#: 18 KB per UAV, so a batch of 3-UAV episodes holds at most ~1,200 of them.
OBSERVATION_BUDGET = 64 * 2**20


@runtime_checkable
class BatchPolicy(Protocol):
    """Anything with ``act_batch(observations, masks) -> actions``.

    ``observations`` is ``(N, *obs)`` float32 (one row per flying UAV, any episode),
    ``masks`` the ``(N, A)`` bool legal moves (a row may be all False: no legal move); the
    result is ``(N,)`` integers in ``[0, A)``.
    """

    def act_batch(self, observations: NDArray[np.float32], masks: NDArray[np.bool_]) -> Any: ...


def has_batch_actions(policy: object) -> bool:
    """Whether ``policy`` offers :meth:`BatchPolicy.act_batch` (a callable attribute)."""
    return callable(getattr(policy, "act_batch", None))


def _batch_actions(policy: Any, obs: NDArray, masks: NDArray, n_actions: int) -> NDArray:
    """The policy's actions as (N,) int64, checked (a wrong answer names the policy)."""
    out = np.asarray(policy.act_batch(obs, masks))
    if out.shape != (len(obs),) or out.dtype.kind not in "iu":
        raise EvaluationError(
            f"{type(policy).__name__}.act_batch returned {out.dtype} of shape {out.shape} for "
            f"{len(obs)} observations: return one integer action per row, shape ({len(obs)},)."
        )
    out = out.astype(np.int64, copy=False)
    if out.size and (out.min() < 0 or out.max() >= n_actions):
        bad = int(out[(out < 0) | (out >= n_actions)][0])
        raise EvaluationError(
            f"{type(policy).__name__}.act_batch returned action {bad}: give actions in "
            f"[0, {n_actions})."
        )
    return out


def _fly_batch(sim: BatchSim, build: ObservationBuilder, policy: Any, b: int) -> tuple:
    """Fly the first ``b`` episodes of ``sim`` (just reset) to their end; return
    ``(arrivals per episode (b,), UAV-steps in env.agents, exposure summed over the UAVs)``."""
    B, m = sim.n_envs, sim.n_uavs
    part = np.arange(B) < b
    actions = np.zeros((B, m), dtype=np.int64)
    # a UAV lost at reset on a dead end (turn-limited) stays in env.agents for one step and is
    # not neutralised: evaluate_policy counts that step (one lost in a kill at the origin: not)
    steps = int((sim.crashed & part[:, None]).sum())
    while True:
        advance = part & ~sim.done
        if not advance.any():
            break
        eps, uavs = np.nonzero(sim.active & advance[:, None])
        actions[:] = 0
        if len(eps):
            eps = eps.astype(np.int64)
            uavs = uavs.astype(np.int64)
            obs, mask = build(eps, uavs)
            masks = mask.view(bool) if mask.dtype.itemsize == 1 else mask.astype(bool)
            actions[eps, uavs] = _batch_actions(policy, obs, masks, sim.n_actions)
            steps += len(eps)
        sim.step_trusted(actions, advance)
    arrivals = sim.arrived[:b].sum(axis=1)
    return arrivals, steps, float(sim.exposure[:b].sum())


# A driver's signature and numpy docstring: alike in shape to evaluation.monte_carlo's and
# the planners' only.
def evaluate_policy_batched(
    scenario: Scenario | str,
    policy: BatchPolicy,
    episodes: int,
    seed: int | None = None,
    *,
    config: SimConfig | None = None,
    batch_size: int | None = None,
    memory_budget: int | None = DEFAULT_MEMORY_BUDGET,
    **options: Any,
) -> MissionReport:
    """Play a batch policy on one map and count arrivals (module doc).

    Parameters
    ----------
    scenario : Scenario or str
        The map (a registered name is resolved with its defaults).
    policy : BatchPolicy
        ``act_batch(observations, masks) -> actions``; the same policy flies every UAV.
    episodes : int
    seed : int, optional
        Seeds the episodes as :func:`~uavthreat_env.evaluation.evaluate_policy` does (module doc).
    config : SimConfig, optional
        The options of the episodes (observation, team, reward, time limit, ...), as the
        ``config`` of the PettingZoo environment; ``**options`` override its fields.
    batch_size : int, optional
        Episodes stepped together (default: as many as fit ``memory_budget`` in simulator state
        and :data:`OBSERVATION_BUDGET` in observations, at most ``episodes``). ``1`` flies the
        episodes of :func:`evaluate_policy` exactly.
    memory_budget : int or None
        Bytes of simulator state per batch (:func:`~uavthreat_env.evaluation.chunk_for_budget`).

    Returns
    -------
    MissionReport
        ``method = "policy-batched"``; ``chunk_size`` is the batch size used.
    """
    episodes = check_int(
        "episodes",
        episodes,
        lo=1,
        hint="give the number of episodes to play",
        error=EvaluationError,
    )
    if not has_batch_actions(policy):
        raise EvaluationError(
            f"policy={policy!r} has no act_batch(observations, masks) method: give a batch "
            "policy, or fly it episode by episode with uavthreat_env.evaluation.evaluate_policy."
        )
    sc = scenario if isinstance(scenario, Scenario) else resolve_scenario(scenario)
    cfg = SimConfig.build(config, **options)
    seeds = episode_seeds(seed, episodes)
    probe = BatchSim(sc, 1, config=cfg, seed=0)
    m = probe.n_uavs
    if batch_size is None:
        dynamic = not probe.shared_belief  # motion, reports, loss evidence or sensing
        size = chunk_for_budget(
            sc.grid.n_cells,
            m,
            memory_budget,
            per_episode_beliefs=dynamic,
            n_events=len(sc.events),
        )
        obs_bytes = (
            4 * m * int(np.prod(ObservationBuilder(probe, cfg.observation, cfg.local_size).shape))
        )
        batch_size = max(1, min(size, OBSERVATION_BUDGET // obs_bytes))
    batch_size = min(
        check_int(
            "batch_size", batch_size, lo=1, hint="give episodes per batch", error=EvaluationError
        ),
        episodes,
    )
    sims: dict[int, tuple[BatchSim, ObservationBuilder]] = {}
    counts = np.zeros(m + 1, dtype=np.int64)
    steps = 0
    exposure = 0.0
    for e0 in range(0, episodes, batch_size):
        b = min(batch_size, episodes - e0)
        s = None if seeds is None else int(seeds[e0])
        if b not in sims:
            sim = BatchSim(sc, b, config=cfg, seed=s)
            sims[b] = (sim, ObservationBuilder(sim, cfg.observation, cfg.local_size))
        else:
            sims[b][0].reset(seed=s)
        sim, build = sims[b]
        arrivals, n_steps, expo = _fly_batch(sim, build, policy, b)
        counts += np.bincount(arrivals, minlength=m + 1)
        steps += n_steps
        exposure += expo
    return MissionReport(
        counts / episodes,
        episodes=episodes,
        counts=counts,
        mean_flight_time=steps / (episodes * m),
        mean_exposure=exposure / (episodes * m),
        method="policy-batched",
        seed=seed,
        chunk_size=batch_size,
    )
