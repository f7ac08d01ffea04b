"""A stable-baselines3 ``VecEnv`` over the batched simulator, with parameter sharing.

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

from uavthreat_env.config import PROGRESS_POTENTIALS, REWARD_TERMS, SimConfig
from uavthreat_env.observations import observation_box, observations
from uavthreat_env.rewards import hop_distance, register_distance
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import make_scenario
from uavthreat_env.sim import BatchSim, SimError, resolve_scenario
from uavthreat_env.validation import check_int, check_map_seeds, check_seed, is_int

__all__ = [
    "UAVVecEnv",
    "UAVVecMonitor",
    "hop_distance",
    "risk_distance",
    "survival_distance",
    "PROGRESS_POTENTIALS",
    "RISK_POTENTIAL_C",
    "SURVIVAL_POTENTIAL_C",
    "DEFAULT_CONFIG",
]

#: c of the Eq. 7 link weights of the ``"risk"`` progress potential (the planner's cost-to-go).
RISK_POTENTIAL_C = 0.05
#: The adapter's defaults: the ``local`` observation (an MLP input, the same size on every map).
DEFAULT_CONFIG = SimConfig(observation="local")


def _cost_to_go(scenario: Scenario, c: float) -> NDArray[np.float64]:
    """The Bellman-Ford cost-to-go to the target on the prior map under the Eq. 7 weights."""
    from planners.bellman_ford import cost_to_go
    from planners.weights import link_weights

    w = link_weights(scenario.risk, c=c)
    return np.asarray(cost_to_go(scenario.grid, w, scenario.target_cell).distance, dtype=np.float64)


def risk_distance(scenario: Scenario) -> NDArray[np.float64]:
    """The Bellman-Ford cost-to-go to the target on the prior map (Eq. 7, c = RISK_POTENTIAL_C):
    the distance of ``progress_potential="risk"``, registered with the core on import (the core
    may not import the planners)."""
    return _cost_to_go(scenario, RISK_POTENTIAL_C)


#: c of the ``"survival"`` potential: small enough that no route trades risk for moves on a
#: task's map, so the cost-to-go follows the reference's route (c = 0), and > 0 so that the
#: potential still grows along a zero-risk route.
SURVIVAL_POTENTIAL_C = 1e-3


def survival_distance(scenario: Scenario) -> NDArray[np.float64]:
    """The cost-to-go of the most probable arrival (Eq. 7, c = SURVIVAL_POTENTIAL_C), capped at
    the origin's: the distance of ``progress_potential="survival"`` (``Phi >= 0``; see
    :mod:`uavthreat_env.rewards` for why)."""
    d = _cost_to_go(scenario, SURVIVAL_POTENTIAL_C)
    return np.minimum(d, d[scenario.origin_cell])


register_distance("risk", risk_distance)
register_distance("survival", survival_distance)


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
    config : SimConfig, optional
        The simulation options (default :data:`DEFAULT_CONFIG`, the ``local`` observation).
    map_seeds : (lo, hi), optional
        A fresh map per episode from this seed range (``scenario`` must then be a registered
        name whose factory takes ``seed``, e.g. ``"random-areas"``).
    scenario_kwargs : dict, optional
        Parameters of a named scenario.
    map_cache : int
        Maps kept built (random maps only).
    seed : int, optional
        Seed of the first :meth:`reset` (later: :meth:`seed`).
    **options
        Fields of :class:`~uavthreat_env.config.SimConfig` overriding ``config``'s, and its flat
        aliases: ``observation`` (``"local"``: a ``local_size``² belief window plus the target
        vector; ``"grid"``: the (4, rows, cols) image, a CNN input; ``"egocentric"``: the map
        re-centred on the UAV, :mod:`uavthreat_env.observations`), ``local_size``, ``reward``,
        ``k``, ``step_cost``, ``max_cycles``, ``threat_speed``, ``report_every``, and the
        shaping terms of the core: ``progress_reward`` (weight w of the potential-based term
        ``gamma Phi(s') - Phi(s)``, ``Phi = w (1 - D(cell) / D(origin))``, ``Phi = 0`` once
        terminated; Ng, Harada & Russell 1999), ``progress`` (D: ``"hops"``, the moves to the
        target, ``"risk"``, the planner's Bellman-Ford cost-to-go of the prior map,
        :func:`risk_distance`, or ``"survival"``, that of the most probable arrival, capped,
        :func:`survival_distance`), ``exposure_cost`` (weight of ``-log(1 - P(S_j))`` per entered
        cell j, the Eq. 6 link weight: the return then sums to ``arrival - exposure_cost x
        (-log survival)``, Eq. 3, 5), ``gamma`` (discount of the shaping term: give the
        learning algorithm's). ``infos[j]["reward_terms"]`` has each term's value.
    """

    def __init__(
        self,
        scenario: Scenario | str = "paper",
        n_episodes: int = 16,
        n_uavs: int | None = None,
        *,
        config: SimConfig | None = None,
        map_seeds: tuple[int, int] | range | None = None,
        scenario_kwargs: dict[str, Any] | None = None,
        map_cache: int = 512,
        seed: int | None = None,
        **options: Any,
    ) -> None:
        if n_uavs is not None:
            options["n_uavs"] = n_uavs
        self.config = SimConfig.build(DEFAULT_CONFIG if config is None else config, **options)
        self.observation_kind = self.config.observation
        self.local_size = self.config.local_size
        self.n_episodes = check_int(
            "n_episodes", n_episodes, 1, hint="give the episodes stepped together"
        )
        check_seed("seed", seed)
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
        # the shaping settings, for reading (the core computes the terms)
        self.progress_reward = self.config.reward_weights["progress"]
        self.progress_potential = self.config.progress_potential
        self.exposure_cost = self.config.reward_weights["exposure"]
        self.gamma = self.config.gamma
        self._map_cache: OrderedDict[int, Scenario] = OrderedDict()
        self._map_cache_size = check_int("map_cache", map_cache, 1, error=SimError)
        self._rng = np.random.default_rng(seed)
        if self.map_seeds is None:
            first = resolve_scenario(scenario, **self.scenario_kwargs)
        else:
            first = self._map(self.map_seeds[0])
        self.scenario = first
        probe = BatchSim(first, 1, config=self.config)
        self.n_uavs = probe.n_uavs
        self.grid = first.grid
        self._box = observation_box(
            self.observation_kind, self.grid, self.local_size, self.config.kinematics
        )
        self._n_actions = int(probe.n_actions)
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
        return BatchSim(sc, n, self.n_uavs, config=self.config, reward_terms=True, seed=child)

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
            # the reward and its terms (mission, shaping) come from the core
            res = sim.step(np.ascontiguousarray(actions[b0 : b0 + B]))
            o, mask = self._observe(g)
            end = (res.terminated | res.truncated) & was_live
            rewards[sl] = np.where(was_live, res.reward, 0.0).reshape(-1)
            dones[sl] = (end | ~was_live).reshape(-1)
            live &= ~end
            flat_live = was_live.reshape(-1)
            j0 = sl.start
            # one list per term, then literal dicts: this runs for every slot of every step
            arrival, step_cost, progress, exposure = res.reward_terms.reshape(
                len(REWARD_TERMS), -1
            ).tolist()
            for j in np.flatnonzero(flat_live).tolist():
                infos[j0 + j] = {
                    "reward_terms": {
                        "arrival": arrival[j],
                        "step_cost": step_cost[j],
                        "progress": progress[j],
                        "exposure": exposure[j],
                    }
                }
            flat_end = end.reshape(-1)
            for j in np.flatnonzero(flat_end):
                b, i = divmod(int(j), m)
                infos[j0 + j] |= {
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
        if is_int(indices):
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
