"""A stable-baselines3 ``VecEnv`` over the batched simulator, with parameter sharing (issue 6).

:class:`UAVVecEnv` presents B episodes x m UAVs of :class:`~uavthreat_env.sim.BatchSim` (the one
copy of the dynamics) as ``num_envs = B * m`` sub-environments, one per (episode, UAV): slot
``j = b * m + i`` is UAV ``i`` of episode ``b``, and one policy flies every UAV (parameter
sharing). SuperSuit is not used: it is semi-deprecated, ``PPO(seed=...)`` fails on its vector
env, and it refuses agents that finish at different times.

What SB3 sees
-------------
SB3 expects every sub-environment to reset itself in the step in which it is done, returning
the first observation of its next episode and the last one in ``infos[j]["terminal_observation"]``.
A UAV of a team may finish (arrive, be neutralised) before its teammates, and its slot cannot
start a new episode until the whole team's episode ends. Slot ``j`` therefore shows:

1. **Flying**: the UAV's observation, its reward, ``done = False``.
2. **The step it finishes** (arrived, neutralised, or truncated at ``max_cycles``):
   its reward, ``done = True``, ``infos[j]["terminal_observation"]`` = its true last observation,
   ``"TimeLimit.truncated"`` (True only for a time-limit stop, so PPO bootstraps from the
   terminal observation), ``"is_success"`` (arrived), ``"reached"`` and ``"neutralised"``. The
   observation returned is the first one of what follows: the fresh episode's if the team's
   episode ended in this step, otherwise a **padding** observation.
3. **Padding**, while teammates fly: a zero observation, reward 0, ``done = True`` every step,
   ``infos[j] = {"padding": True, "terminal_observation": zeros, "TimeLimit.truncated": False}``
   and an all-True action mask; the action is ignored. Every padding step is a one-step
   "episode" of return 0 that begins and ends in the zero observation, so nothing leaks into
   the value targets of real episodes (no bootstrapping across it: it is done).
4. When the team's episode ends, the simulator resets it and every slot of that episode
   returns the fresh first observation.

SB3 counts every slot-step as a timestep, padding included: with teams, ``learn(T)`` sees fewer
than T real UAV steps (a UAV that loiters until the time limit keeps its teammates padded: a
time limit not far above the needed path keeps the share small).

A UAV lost in the origin at reset flies zero steps: its slot reports ``done`` (neutralised, reward
0) on the first step, as the simulator reports it.

Monitoring. SB3's ``VecMonitor`` counts every step of every slot, so it would log each padding
step as an episode of return 0 and length 1. :class:`UAVVecMonitor` is a ``VecMonitor`` that
skips padding steps (``info["padding"]``): its ``info["episode"]`` returns and lengths are the
true per-UAV episode returns and lengths (steps from the origin to the UAV's own end). With
m = 1 there is never any padding and both monitors agree.

Action masks: ``env_method("action_masks")`` returns one (D,) bool mask per slot, the interface
of sb3-contrib's ``MaskablePPO``. Seeding: :meth:`seed` (called by ``PPO(seed=...)``) takes
effect at the next :meth:`reset`, as SB3 specifies; the same seed gives the same episodes.

Random maps. With ``map_seeds=(lo, hi)`` every episode flies a fresh map
``make_scenario(scenario, seed=s, **scenario_kwargs)``, ``s`` drawn uniformly from ``[lo, hi)``
by the adapter's generator (keep training and held-out evaluation ranges disjoint). Each episode
then has its own ``BatchSim`` (B = 1), rebuilt on a new map at its end; maps are cached
(``map_cache`` of them), since building one costs more than an episode of steps.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvStepReturn,
)
from stable_baselines3.common.vec_env.vec_monitor import VecMonitor

from uavthreat_env.observations import check_observation, observation_box, observations
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import make_scenario
from uavthreat_env.sim import BatchSim, SimError, resolve_scenario

__all__ = [
    "UAVVecEnv",
    "UAVVecMonitor",
    "check_map_seeds",
    "hop_distance",
    "PROGRESS_POTENTIALS",
]

#: Potentials of the shaping term: ``"hops"`` (moves to the target, ignoring risk) or
#: ``"risk"`` (the planner's Bellman-Ford cost-to-go, Eq. 7 with c = RISK_POTENTIAL_C).
PROGRESS_POTENTIALS = ("hops", "risk")
RISK_POTENTIAL_C = 0.05


def check_map_seeds(map_seeds: object, name: str = "map_seeds") -> tuple[int, int] | None:
    """``None`` or a seed range ``(lo, hi)`` with ``0 <= lo < hi`` (``range`` accepted)."""
    if map_seeds is None:
        return None
    if isinstance(map_seeds, range):
        if map_seeds.step != 1:
            raise ValueError(f"{name}={map_seeds!r} must be a contiguous range (step 1).")
        map_seeds = (map_seeds.start, map_seeds.stop)
    try:
        lo, hi = map_seeds  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}={map_seeds!r} is not a seed range: give (lo, hi) with 0 <= lo < hi."
        ) from None
    ok = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (lo, hi))
    if not ok or not 0 <= lo < hi:
        raise ValueError(
            f"{name}={map_seeds!r} is not a seed range: give two ints (lo, hi) with 0 <= lo < hi."
        )
    return int(lo), int(hi)


class UAVVecEnv(VecEnv):
    """B episodes x m UAVs of the simulator as ``B * m`` SB3 sub-environments (module doc).

    Parameters
    ----------
    scenario : Scenario or str
        The mission (a registered name such as ``"paper"``, ``"tiny"``, ``"random-areas"``).
    n_episodes : int
        Episodes B stepped together; ``num_envs = B * n_uavs``.
    n_uavs : int, optional
        Team size m (default the scenario's).
    observation : {"local", "grid"}
        ``"local"``: a ``local_size``² belief window plus the target vector (an MLP input, the
        same size on every map); ``"grid"``: the (4, rows, cols) image (a CNN input).
    reward, k, step_cost, max_cycles, threat_speed, report_every
        As :class:`~uavthreat_env.sim.BatchSim` (``reward`` in ``individual``, ``team``,
        ``at_least_k``; ``step_cost`` per step of an active UAV).
    map_seeds : (lo, hi), optional
        A fresh map per episode from this seed range (``scenario`` must then be a registered
        name whose factory takes ``seed``, e.g. ``"random-areas"``).
    scenario_kwargs : dict, optional
        Parameters of a named scenario.
    progress_reward : float
        Weight w of a potential-based shaping term ``gamma Phi(s') - Phi(s)`` added to the
        mission reward, ``Phi = w (1 - D(cell) / D(origin))`` and ``Phi = 0`` once the UAV is
        terminated (Ng, Harada & Russell 1999: the optimal policies are unchanged). 0
        (default): the mission reward alone.
    progress : {"hops", "risk"}
        D of the potential: ``"hops"`` the moves to the target ignoring risk; ``"risk"`` the
        Bellman-Ford cost-to-go of the belief map (Eq. 7 weights, c = 0.05, §5-6), the
        planner's own value, computed once per map (a heuristic, not the policy: the agent
        still acts from its observation alone).
    exposure_cost : float
        Weight of a dense cost ``-log(1 - P(S_j))`` per entered cell j (the Eq. 6 link weight on
        the belief): the return then sums to ``arrival - exposure_cost x (-log survival)``
        (Eq. 3, 5), so the agent trades path length against risk as the planner does instead of
        only through the discount. 0 (default): no such term.
    gamma : float
        Discount of the shaping term: give the learning algorithm's.
    map_cache : int
        Maps kept built (random maps only).
    seed : int, optional
        Seed of the first :meth:`reset` (later: :meth:`seed`).
    """

    def __init__(
        self,
        scenario: Scenario | str = "paper",
        n_episodes: int = 16,
        n_uavs: int | None = None,
        *,
        observation: str = "local",
        local_size: int = 7,
        reward: str = "individual",
        k: int = 1,
        step_cost: float = 0.0,
        max_cycles: int | None = None,
        threat_speed: float | None = None,
        report_every: int | None = None,
        map_seeds: tuple[int, int] | range | None = None,
        scenario_kwargs: dict[str, Any] | None = None,
        progress_reward: float = 0.0,
        progress: str = "hops",
        exposure_cost: float = 0.0,
        gamma: float = 0.99,
        map_cache: int = 512,
        seed: int | None = None,
    ) -> None:
        self.observation_kind, self.local_size = check_observation(observation, local_size)
        if (
            isinstance(n_episodes, bool)
            or not isinstance(n_episodes, (int, np.integer))
            or n_episodes < 1
        ):
            raise ValueError(
                f"n_episodes={n_episodes!r} must be an int >= 1 (episodes stepped together)."
            )
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ValueError(f"seed={seed!r} must be None or an int >= 0.")
        self.map_seeds = check_map_seeds(map_seeds)
        self.scenario_kwargs = dict(scenario_kwargs or {})
        if self.map_seeds is not None:
            if not isinstance(scenario, str):
                raise ValueError(
                    f"map_seeds={map_seeds!r} needs a registered scenario name (e.g. 'random-areas'), "
                    f"not {type(scenario).__name__}: the adapter builds a fresh map per episode."
                )
            if "seed" in self.scenario_kwargs:
                raise ValueError(
                    "scenario_kwargs has 'seed' and map_seeds is set: the map seed comes from "
                    "map_seeds; drop one of them."
                )
        self.scenario_name = scenario if isinstance(scenario, str) else None
        self.n_episodes = int(n_episodes)
        self._sim_kwargs = dict(
            max_cycles=max_cycles,
            threat_speed=threat_speed,
            report_every=report_every,
            reward=reward,
            k=k,
            step_cost=step_cost,
        )
        try:
            self.progress_reward = float(progress_reward)
            self.gamma = float(gamma)
        except (TypeError, ValueError):
            raise ValueError(
                f"progress_reward={progress_reward!r} and gamma={gamma!r} must be numbers."
            ) from None
        if not (np.isfinite(self.progress_reward) and self.progress_reward >= 0.0):
            raise ValueError(
                f"progress_reward={progress_reward!r} must be a finite weight >= 0 (0: no shaping)."
            )
        try:
            self.exposure_cost = float(exposure_cost)
        except (TypeError, ValueError):
            raise ValueError(f"exposure_cost={exposure_cost!r} must be a number >= 0.") from None
        if not (np.isfinite(self.exposure_cost) and self.exposure_cost >= 0.0):
            raise ValueError(
                f"exposure_cost={exposure_cost!r} must be a finite weight >= 0 (0: no exposure term)."
            )
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(
                f"gamma={gamma!r} must lie in (0, 1]: give the discount of the learning algorithm."
            )
        if progress not in PROGRESS_POTENTIALS:
            raise ValueError(f"progress={progress!r} is unknown: use one of {PROGRESS_POTENTIALS}.")
        self.progress = progress
        self._phi_cache: dict[tuple, tuple[Scenario, NDArray[np.float64]]] = {}
        self._map_cache: OrderedDict[int, Scenario] = OrderedDict()
        self._map_cache_size = max(int(map_cache), 1)
        self._rng = np.random.default_rng(seed)
        if self.map_seeds is None:
            first = resolve_scenario(scenario, **self.scenario_kwargs)
        else:
            first = self._map(self.map_seeds[0])
        self.scenario = first
        probe = BatchSim(first, 1, n_uavs, **self._sim_kwargs)
        self.n_uavs = probe.n_uavs
        self.grid = first.grid
        self._box = observation_box(self.observation_kind, self.grid, self.local_size)
        self._n_actions = int(probe.max_degree)
        self.render_mode = None
        N = self.n_episodes * self.n_uavs
        # slot j = b * m + i: episode b, UAV i (ascending within each simulator group)
        self._sims: list[BatchSim] = []
        self._build_sims()
        self._live = np.ones((self.n_episodes, self.n_uavs), dtype=bool)
        self._actions: NDArray[np.int64] | None = None
        self._masks = np.ones((N, self._n_actions), dtype=bool)
        self._zero = np.zeros(self._box.shape, dtype=np.float32)
        super().__init__(N, self._box, spaces.Discrete(self._n_actions))
        if seed is not None:
            self.seed(seed)

    # ------------------------------------------------------------------ simulators
    def _map(self, s: int) -> Scenario:
        sc = self._map_cache.get(s)
        if sc is None:
            sc = make_scenario(self.scenario_name, seed=s, **self.scenario_kwargs)
            self._map_cache[s] = sc
            if len(self._map_cache) > self._map_cache_size:
                self._map_cache.popitem(last=False)
        else:
            self._map_cache.move_to_end(s)
        return sc

    def _draw_map(self) -> Scenario:
        assert self.map_seeds is not None
        sc = self._map(int(self._rng.integers(*self.map_seeds)))
        if sc.grid.shape != self.grid.shape or sc.grid.max_degree != self.grid.max_degree:
            raise ValueError(
                f"map of scenario {self.scenario_name!r} has grid {sc.grid}, the first map {self.grid}: "
                "a fresh map per episode needs the same grid shape (fix rows/cols/grid)."
            )
        return sc

    def _new_sim(self, sc: Scenario, n: int) -> BatchSim:
        child = np.random.default_rng(self._rng.integers(0, 2**63))
        return BatchSim(sc, n, self.n_uavs, seed=child, **self._sim_kwargs)

    def _build_sims(self) -> None:
        if self.map_seeds is None:
            self._sims = [self._new_sim(self.scenario, self.n_episodes)]
        else:
            self._sims = [self._new_sim(self._draw_map(), 1) for _ in range(self.n_episodes)]
        # (first episode, episode indices, UAV indices) of every simulator, for observations()
        self._groups = []
        b0 = 0
        for sim in self._sims:
            B, m = sim.n_envs, sim.n_uavs
            eps = np.repeat(np.arange(B, dtype=np.int64), m)
            uavs = np.tile(np.arange(m, dtype=np.int64), B)
            self._groups.append((b0, eps, uavs))
            b0 += B

    def _potential(self, sim: BatchSim) -> NDArray[np.float64]:
        """Phi per cell: progress_reward * (1 - hops(cell -> target) / hops(origin -> target))."""
        key = (id(sim.scenario), sim.origin, sim.target)
        entry = self._phi_cache.get(key)
        # the scenario is kept with its table, so an id reused after garbage collection misses
        phi = entry[1] if entry is not None and entry[0] is sim.scenario else None
        if phi is None:
            if self.progress == "hops":
                d = hop_distance(sim.grid.neighbors, sim.target).astype(np.float64)
                d[d < 0] = np.inf
            else:
                from planners.bellman_ford import cost_to_go
                from planners.weights import link_weights

                w = link_weights(sim.scenario.risk, c=RISK_POTENTIAL_C)
                d = np.asarray(cost_to_go(sim.grid, w, sim.target).distance, dtype=np.float64)
            finite = np.isfinite(d)
            d[~finite] = d[finite].max() if finite.any() else 1.0
            scale = max(float(d[sim.origin]), 1e-9)
            # 0 in the origin, progress_reward in the target: dying loses the progress made,
            # idling near the target costs (1 - gamma) Phi per step (no bonus for loitering)
            phi = self.progress_reward * (1.0 - d / scale)
            if len(self._phi_cache) > self._map_cache_size:
                self._phi_cache.clear()
            self._phi_cache[key] = (sim.scenario, phi)
        return phi

    @property
    def sims(self) -> list[BatchSim]:
        """The simulators under the adapter (one; or one per episode with random maps)."""
        return self._sims

    # ------------------------------------------------------------------ observations
    def _observe(self, g: int) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        sim = self._sims[g]
        _, eps, uavs = self._groups[g]
        obs, mask = observations(sim, eps, uavs, self.observation_kind, self.local_size)
        mask = mask.astype(bool)
        mask[~mask.any(axis=1)] = (
            True  # no legal move: any action (the simulator keeps it in place)
        )
        return obs, mask

    def _slots(self, g: int) -> slice:
        b0 = self._groups[g][0]
        return slice(b0 * self.n_uavs, (b0 + self._sims[g].n_envs) * self.n_uavs)

    def _all_obs(self) -> NDArray[np.float32]:
        out = np.empty((self.num_envs, *self._box.shape), dtype=np.float32)
        for g in range(len(self._sims)):
            sl = self._slots(g)
            out[sl], self._masks[sl] = self._observe(g)
        return out

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> NDArray[np.float32]:
        """Reset every episode (with the seed given to :meth:`seed`, if any) -> (N, *obs)."""
        seed = self._seeds[0]
        if seed is not None:  # every draw below (maps, simulator streams) follows from it
            self._rng = np.random.default_rng(seed)
        if self.map_seeds is not None:
            self._build_sims()  # fresh maps
        else:
            for sim in self._sims:
                sim.reset(np.random.default_rng(self._rng.integers(0, 2**63)))
        self._reset_seeds()
        self._reset_options()
        self._live[:] = True
        self._actions = None
        obs = self._all_obs()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions)
        if a.shape == (self.num_envs, 1):
            a = a.reshape(self.num_envs)
        if a.shape != (self.num_envs,) or a.dtype.kind not in "iu":
            raise SimError(
                f"actions has shape {a.shape} and dtype {a.dtype}: give ({self.num_envs},) int "
                f"directions in [0, {self._n_actions})."
            )
        bad = self._live.reshape(-1) & ((a < 0) | (a >= self._n_actions))
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise SimError(
                f"actions[{j}]={int(a[j])} is outside Discrete({self._n_actions}): give an int in range."
            )
        # padding slots' actions are ignored: any value, replaced by 0
        self._actions = np.where(self._live.reshape(-1), a, 0).astype(np.int64)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise SimError("step_wait() without step_async(): call step(actions) or reset() first.")
        N, m = self.num_envs, self.n_uavs
        obs = np.empty((N, *self._box.shape), dtype=np.float32)
        rewards = np.zeros(N, dtype=np.float32)
        dones = np.zeros(N, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(N)]
        actions = self._actions.reshape(self.n_episodes, m)
        self._actions = None
        for g, sim in enumerate(self._sims):
            b0 = self._groups[g][0]
            B = sim.n_envs
            sl = self._slots(g)
            live = self._live[b0 : b0 + B]  # (B, m) view: UAVs whose end is not reported yet
            was_live = live.copy()
            before = sim.position.copy()
            expo_before = sim.exposure.copy()
            res = sim.step(np.ascontiguousarray(actions[b0 : b0 + B]))
            o, mask = self._observe(g)
            end = (res.terminated | res.truncated) & was_live
            r = res.reward
            if self.exposure_cost > 0.0:
                # the Eq. 6 link weight -log(1 - P(S)) of the entered cell (belief), finite
                # because masked moves are never entered
                r = r - self.exposure_cost * np.minimum(sim.exposure - expo_before, 50.0)
            if self.progress_reward > 0.0:
                # potential-based shaping (Ng et al. 1999): gamma Phi(s') - Phi(s), Phi = 0 once
                # terminated, so the optimal policies of the mission reward are unchanged
                phi = self._potential(sim)
                after = np.where(res.terminated, 0.0, phi[sim.position])
                r = r + self.gamma * after - phi[before]
            rewards[sl] = np.where(was_live, r, 0.0).reshape(-1)
            dones[sl] = (end | ~was_live).reshape(-1)
            live &= ~end
            flat_end = end.reshape(-1)
            j0 = sl.start
            for j in np.flatnonzero(flat_end):
                b, i = divmod(int(j), m)
                infos[j0 + j] = {
                    "terminal_observation": o[j].copy(),
                    "TimeLimit.truncated": bool(res.truncated[b, i] and not res.terminated[b, i]),
                    "is_success": bool(res.arrived[b, i]),
                    "reached": bool(sim.arrived[b, i]),
                    "neutralised": bool(sim.neutralised[b, i]),
                }
            for j in np.flatnonzero(~was_live.reshape(-1)):
                infos[j0 + j] = {
                    "padding": True,
                    "terminal_observation": self._zero.copy(),
                    "TimeLimit.truncated": False,
                }
            pad = ~live.reshape(-1)  # finished, waiting for the team: zero observation
            o[pad] = 0.0
            mask[pad] = True
            if sim.done.any():
                ended = sim.done.copy()
                if self.map_seeds is None:
                    sim.reset_episodes(ended)
                else:  # one episode per simulator: a fresh map
                    sim = self._new_sim(self._draw_map(), 1)
                    self._sims[g] = sim
                live[ended] = True
                o2, mask2 = self._observe(g)
                rows = np.repeat(ended, m)
                o[rows] = o2[rows]
                mask[rows] = mask2[rows]
            obs[sl] = o
            self._masks[sl] = mask
        return obs, rewards, dones, infos

    def action_masks(self) -> NDArray[np.bool_]:
        """(N, D) bool legal moves of every slot (all True for padding slots)."""
        return self._masks.copy()

    def close(self) -> None:
        self._sims = []

    def _indices(self, indices: VecEnvIndices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return list(indices)  # type: ignore[arg-type]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The adapter's attribute, once per requested slot (all slots share the adapter)."""
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"set_attr({attr_name!r}): the sub-environments of UAVVecEnv share one simulator; "
            "set options in the constructor instead."
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """``env_method("action_masks")``: one (D,) bool mask per slot (MaskablePPO)."""
        if method_name != "action_masks":
            raise AttributeError(
                f"env_method({method_name!r}) is not supported by UAVVecEnv: only 'action_masks' is."
            )
        idx = self._indices(indices)
        return [self._masks[j].copy() for j in idx]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


def hop_distance(neighbors: NDArray[np.int64], target: int) -> NDArray[np.int64]:
    """Moves from every cell to ``target`` ignoring risk (breadth-first search), -1 if unreachable."""
    n = neighbors.shape[0]
    dist = np.full(n, -1, dtype=np.int64)
    dist[target] = 0
    frontier = np.array([target], dtype=np.int64)
    d = 0
    # the grids' neighbour relation is symmetric, so distances to the target are distances from it
    while frontier.size:
        d += 1
        nb = neighbors[frontier].reshape(-1)
        nb = np.unique(nb[nb >= 0])
        nb = nb[dist[nb] < 0]
        dist[nb] = d
        frontier = nb
    return dist


class UAVVecMonitor(VecMonitor):
    """A ``VecMonitor`` that does not count padding steps (``info["padding"]``).

    Its ``info["episode"]`` (``r``, ``l``, ``t``) are the true per-UAV episode returns and lengths
    of a :class:`UAVVecEnv`: a padding step adds neither reward nor length, and its ``done`` does
    not close an episode. Everything else is SB3's ``VecMonitor``.
    """

    def step_wait(self) -> VecEnvStepReturn:
        import time

        obs, rewards, dones, infos = self.venv.step_wait()
        real = np.array([not info.get("padding", False) for info in infos], dtype=bool)
        self.episode_returns += np.where(real, rewards, 0.0).astype(np.float32)
        self.episode_lengths += real.astype(np.int32)
        new_infos = list(infos[:])
        for i in np.flatnonzero(np.asarray(dones) & real):
            info = infos[i].copy()
            episode_info = {
                "r": self.episode_returns[i],
                "l": self.episode_lengths[i],
                "t": round(time.time() - self.t_start, 6),
            }
            for key in self.info_keywords:
                episode_info[key] = info[key]
            info["episode"] = episode_info
            self.episode_count += 1
            self.episode_returns[i] = 0
            self.episode_lengths[i] = 0
            if self.results_writer:
                self.results_writer.write_row(episode_info)
            new_infos[i] = info
        return obs, rewards, dones, new_infos


def slot_of(episode: int, uav: int, n_uavs: int) -> int:
    """The slot index of UAV ``uav`` of episode ``episode`` (``episode * n_uavs + uav``)."""
    return episode * n_uavs + uav
