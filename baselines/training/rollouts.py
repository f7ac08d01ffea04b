"""B episodes x m UAVs of the batched simulator as arrays, for on-policy trainers.

:class:`RolloutEnv` steps :class:`~uavthreat_env.sim.BatchSim` (the one copy of the dynamics)
with numpy arrays and no per-episode Python: every call handles all N = B m agent slots at once
(slot ``n = b * m + i`` is UAV ``i`` of episode ``b``). It is what
:mod:`baselines.training.batched_ppo` rolls out; the SB3 adapter
(:class:`~baselines.training.vec_env.UAVVecEnv`) builds the per-slot dicts SB3 needs instead.

What a step returns (:class:`RolloutStep`, per slot, N = B m)
------------------------------------------------------------
``reward``     float32 (N,): the simulator's weighted reward terms (0 for a slot not flying)
``flying``     bool (N,): the UAV was in the mission *before* the step, so its action counted
               and the transition enters the loss; a UAV that finished before its team (arrived,
               neutralised) is not flying until its episode's reset
``terminated`` bool (N,): the flight ended this step by arrival or loss (no bootstrap)
``truncated``  bool (N,): the flight was cut by the time limit ``max_cycles`` this step (the
               trainer bootstraps from the value of ``final_obs`` / ``final_state``)
``final_obs``  (K, *obs) observations of the K truncated slots (``truncated_slots``), taken
               after the step and before the reset; ``final_state`` (K, *state) their episodes'
               global state (only with ``with_state``)
``arrived``    bool (N,): the UAV arrived this step; ``episode_done`` int: episodes that ended
               this step; ``episode_success``: how many of those had at least ``k`` arrivals

After :meth:`RolloutEnv.step`, ``env.obs`` / ``env.mask`` / ``env.state`` / ``env.flying`` are the
next observations: ended episodes are already reset (same-step reset).

Random maps
-----------
With ``map_seeds=(lo, hi)`` the B episodes are split into groups of ``episodes_per_map``, each a
:class:`BatchSim` on one map ``make_scenario(scenario, seed=s)`` with ``s`` drawn uniformly from
the range. A group resets its finished episodes on its map until it has run ``map_steps`` steps;
then it lets its running episodes finish (its finished ones wait, not flying, and count no
steps) and moves, all at once, to a fresh map; flights still running ``map_steps`` steps into
that wait are cut short (reported ``truncated``, so the trainer bootstraps them, as at a time
limit). ``map_steps`` defaults to ``min(max_cycles, 64)``. ``episodes_per_map=1, map_steps=1`` is a fresh map
for every episode, as in :class:`~baselines.training.vec_env.UAVVecEnv`; larger groups cost less
Python per step (one kernel call per group) at the price of maps shared by a few episodes.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavthreat_env.config import SimConfig
from uavthreat_env.observations import batched_state, observation_box, observations
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import make_scenario
from uavthreat_env.sim import BatchSim, resolve_scenario
from uavthreat_env.validation import check_int, check_map_seeds

__all__ = ["RolloutEnv", "RolloutStep"]

#: Maps kept built by a random-map env (building one costs about as much as 20 steps of B=16).
MAP_CACHE = 2048


class RolloutStep(NamedTuple):
    """One step of every slot (module doc)."""

    reward: NDArray[np.float32]  # (N,)
    flying: NDArray[np.bool_]  # (N,)
    terminated: NDArray[np.bool_]  # (N,)
    truncated: NDArray[np.bool_]  # (N,)
    truncated_slots: NDArray[np.int64]  # (K,)
    final_obs: NDArray[np.float32]  # (K, *obs)
    final_state: NDArray[np.float32] | None  # (K, *state)
    arrived: NDArray[np.bool_]  # (N,)
    episode_done: int
    episode_success: int


@dataclass
class _Group:
    """Episodes ``b0 .. b0 + sim.n_envs`` on one simulator (one map)."""

    sim: BatchSim
    b0: int
    age: int = 0  # steps run on this map
    held: NDArray[np.bool_] | None = None  # (B_g,) finished, waiting for the map change


class RolloutEnv:
    """B episodes x m UAVs as arrays (module doc).

    Parameters
    ----------
    scenario : Scenario or str
        The mission, or a registered name (needed with ``map_seeds``).
    n_episodes : int
        Episodes B stepped together.
    config : SimConfig
        Simulation options (observation, team size, reward weights, time limit, ...).
    map_seeds : (lo, hi), optional
        Random maps from this seed range (module doc).
    scenario_kwargs : dict, optional
        Parameters of a named scenario.
    episodes_per_map, map_steps : int
        Random maps only: episodes per map group and the steps a group keeps its map
        (default ``min(max_cycles, 64)``).
    with_state : bool
        Fill ``env.state`` (B, 2 + m, rows, cols), the global state of
        :func:`~uavthreat_env.observations.batched_state`, for a centralised critic.
    seed : int
        Seeds the maps drawn and every simulator's stream.
    """

    def __init__(
        self,
        scenario: Scenario | str,
        n_episodes: int,
        config: SimConfig,
        *,
        map_seeds: tuple[int, int] | None = None,
        scenario_kwargs: dict[str, Any] | None = None,
        episodes_per_map: int = 16,
        map_steps: int | None = None,
        with_state: bool = False,
        seed: int = 0,
    ) -> None:
        self.B = check_int("n_episodes", n_episodes, 1, hint="give the episodes stepped together")
        self.config = config
        self.map_seeds = check_map_seeds(map_seeds)
        self.scenario_name = scenario if isinstance(scenario, str) else None
        self.scenario_kwargs = dict(scenario_kwargs or {})
        self.with_state = bool(with_state)
        self._rng = np.random.default_rng(seed)
        self._cache: OrderedDict[int, Scenario] = OrderedDict()
        self._index_cache: dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]] = {}
        if config.progress_potential != "hops" and config.reward_weights["progress"] > 0:
            # the planner's cost-to-go is registered with the core by the SB3 adapter's module
            import baselines.training.vec_env  # noqa: F401
        if self.map_seeds is None:
            first = resolve_scenario(scenario, **self.scenario_kwargs)
            sizes = [self.B]
        else:
            if self.scenario_name is None:
                raise ValueError(
                    f"map_seeds={map_seeds!r} needs a registered scenario name, not "
                    f"{type(scenario).__name__}: the env builds a fresh map per group."
                )
            e = check_int("episodes_per_map", episodes_per_map, 1, hint="give episodes per map")
            sizes = [min(e, self.B - b0) for b0 in range(0, self.B, e)]
            first = self._draw_map()
        self.scenario = first
        probe = BatchSim(first, 1, config=config)
        self.m = probe.n_uavs
        self.k = probe.k if probe.reward_mode == "at_least_k" else 1
        self.max_cycles = probe.max_cycles
        self.n_actions = int(probe.n_actions)
        self.grid = first.grid
        self.map_steps = check_int(
            "map_steps", min(self.max_cycles, 64) if map_steps is None else map_steps, 1
        )
        box = observation_box(config.observation, self.grid, config.local_size, config.kinematics)
        self.obs_shape: tuple[int, ...] = tuple(box.shape)
        self.state_shape = (2 + self.m, self.grid.rows, self.grid.cols)
        self.N = self.B * self.m
        groups, b0 = [], 0
        for size in sizes:
            sc = first if b0 == 0 or self.map_seeds is None else self._draw_map()
            groups.append(_Group(self._new_sim(sc, size), b0))
            b0 += size
        self.groups: list[_Group] = groups
        self.obs = np.zeros((self.N, *self.obs_shape), dtype=np.float32)
        self.mask = np.ones((self.N, self.n_actions), dtype=bool)
        self.flying = np.zeros(self.N, dtype=bool)
        self.state = np.zeros((self.B, *self.state_shape), dtype=np.float32) if with_state else None
        self.uav_index = np.tile(np.arange(self.m, dtype=np.int64), self.B)  # (N,)
        for g in self.groups:
            self._observe(g)

    # ------------------------------------------------------------------ maps, simulators
    def _draw_map(self) -> Scenario:
        assert self.map_seeds is not None and self.scenario_name is not None
        s = int(self._rng.integers(*self.map_seeds))
        sc = self._cache.get(s)
        if sc is None:
            sc = make_scenario(self.scenario_name, seed=s, **self.scenario_kwargs)
            self._cache[s] = sc
            if len(self._cache) > MAP_CACHE:
                self._cache.popitem(last=False)
        if hasattr(self, "grid") and sc.grid.shape != self.grid.shape:
            raise ValueError(
                f"map seed {s} of {self.scenario_name!r} has grid {sc.grid.shape}, the first map "
                f"{self.grid.shape}: random maps need one grid shape (fix rows/cols)."
            )
        return sc

    def _new_sim(self, sc: Scenario, n: int) -> BatchSim:
        child = np.random.default_rng(self._rng.integers(0, 2**63))
        return BatchSim(sc, n, config=self.config, seed=child)

    # ------------------------------------------------------------------ observations
    def _indices(self, n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(episode, UAV) of the n m slots of a group of n episodes (cached per size)."""
        idx = self._index_cache.get(n)
        if idx is None:
            m = self.m
            idx = (np.repeat(np.arange(n, dtype=np.int64), m), np.tile(np.arange(m), n))
            self._index_cache[n] = idx
        return idx

    def _observe(self, g: _Group) -> None:
        """Write ``obs``, ``mask``, ``flying`` (and ``state``) of the group's slots."""
        sim, m = g.sim, self.m
        eps, uavs = self._indices(sim.n_envs)
        o, mk = observations(sim, eps, uavs, self.config.observation, self.config.local_size)
        mk = mk.view(bool) if mk.dtype.itemsize == 1 else mk.astype(bool)
        mk[~mk.any(axis=1)] = True  # no legal move: any action (the UAV stays or is lost)
        sl = slice(g.b0 * m, (g.b0 + sim.n_envs) * m)
        self.obs[sl] = o
        self.mask[sl] = mk
        fly = sim.active.reshape(-1)
        if g.held is not None:
            fly = fly & ~np.repeat(g.held, m)
        self.flying[sl] = fly
        if self.state is not None:
            self.state[g.b0 : g.b0 + sim.n_envs] = batched_state(sim)

    # ------------------------------------------------------------------ stepping
    def step(self, actions: NDArray[np.int64]) -> RolloutStep:
        """Advance every episode by one step with ``actions`` (N,) (module doc)."""
        N, m = self.N, self.m
        a = np.ascontiguousarray(np.asarray(actions, dtype=np.int64).reshape(self.B, m))
        reward = np.zeros(N, dtype=np.float32)
        term = np.zeros(N, dtype=bool)
        trunc = np.zeros(N, dtype=bool)
        arrived = np.zeros(N, dtype=bool)
        flying = self.flying.copy()
        final_obs, final_state, trunc_slots = [], [], []
        n_done = n_success = 0
        for g in self.groups:
            sim = g.sim
            Bg = sim.n_envs
            sl = slice(g.b0 * m, (g.b0 + Bg) * m)
            advance = np.ones(Bg, dtype=bool) if g.held is None else ~g.held
            fly_g = flying[sl].reshape(Bg, m)
            res = sim.step_trusted(a[g.b0 : g.b0 + Bg], advance)
            g.age += 1
            # a group that has drained for map_steps more steps cuts its last flights short
            force = self.map_seeds is not None and g.age >= 2 * self.map_steps
            reward[sl] = np.where(fly_g, res.reward, 0.0).reshape(-1)
            te = res.terminated & fly_g
            tr = (res.truncated | force) & fly_g & ~te & (sim.active | res.truncated)
            term[sl] = te.reshape(-1)
            trunc[sl] = tr.reshape(-1)
            arrived[sl] = (res.arrived & fly_g).reshape(-1)
            ended = (sim.done | force) & advance  # episodes that ended this step
            if tr.any():
                be, ie = np.nonzero(tr)
                o, _ = observations(sim, be, ie, self.config.observation, self.config.local_size)
                final_obs.append(o)
                trunc_slots.append((g.b0 + be) * m + ie)
                if self.state is not None:
                    final_state.append(batched_state(sim, be))
            if ended.any():
                n_done += int(ended.sum())
                n_success += int((sim.arrived[ended].sum(axis=1) >= self.k).sum())
            self._after_step(g, ended)
        K = sum(len(s) for s in trunc_slots)
        return RolloutStep(
            reward=reward,
            flying=flying,
            terminated=term,
            truncated=trunc,
            truncated_slots=np.concatenate(trunc_slots) if K else np.zeros(0, dtype=np.int64),
            final_obs=(
                np.concatenate(final_obs) if K else np.zeros((0, *self.obs_shape), dtype=np.float32)
            ),
            final_state=(np.concatenate(final_state) if K and self.state is not None else None),
            arrived=arrived,
            episode_done=n_done,
            episode_success=n_success,
        )

    def _after_step(self, g: _Group, ended: NDArray[np.bool_]) -> None:
        """Reset the group's ended episodes (same map), hold them while the group drains for a
        map change, or move the drained group to a fresh map; then observe."""
        sim = g.sim
        if self.map_seeds is not None and g.age >= self.map_steps:
            held = ended if g.held is None else (g.held | ended)
            if g.age >= 2 * self.map_steps:
                held[:] = True  # cut short in step(): truncated, bootstrapped
            if held.all():  # drained: every episode of the group starts on a fresh map
                g.sim = self._new_sim(self._draw_map(), sim.n_envs)
                g.age, g.held = 0, None
                self._observe(g)
                return
            g.held = held
            self._observe(g)
            return
        if ended.any():
            sim.reset_episodes(ended)
        self._observe(g)

    def reset(self) -> None:
        """Reset every episode (the maps of a random-map env are kept)."""
        for g in self.groups:
            g.sim.reset_episodes(np.ones(g.sim.n_envs, dtype=bool))
            g.held = None
            g.age = 0
            self._observe(g)
