"""Single-UAV Gymnasium environments over the simulation core.

* :class:`UAVThreatEnv` — a ``gymnasium.Env`` with one UAV (one episode of
  :class:`~uavthreat_env.sim.BatchSim`, B = 1, m = 1).
* :class:`UAVThreatVectorEnv` — a ``gymnasium.vector.VectorEnv`` of ``num_envs`` such episodes
  stepped together by one ``BatchSim`` (B = ``num_envs``): the registered ``vector_entry_point``,
  so ``gymnasium.make_vec("uavthreat/UAVThreat-v0", num_envs=N)`` runs the batched simulator.

Both share the spaces, observations and rules of the PettingZoo environment
(:class:`uavthreat_env.envs.pettingzoo_env.UAVThreatParallelEnv`); the dynamics are the simulator's.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ..config import REWARD_TERMS, SimConfig
from ..scenario import Scenario
from ..sim import SimError
from ..validation import check_int, check_seed
from . import render as _render
from .adapter import (
    RENDER_MODES,
    REWARD_TERM_KEYS,
    SimAdapter,
    check_action,
    check_reset_options,
    make_adapter_sim,
    replace_masked_turns,
    scene_of,
    uav_infos,
)

__all__ = ["UAVThreatEnv", "UAVThreatVectorEnv", "AUTORESET_MODES"]

#: The autoreset modes of :class:`UAVThreatVectorEnv` (all three of Gymnasium's).
AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)


def _check_gym_seed(seed: object, num_envs: int | None = None) -> int | np.random.Generator | None:
    """``seed`` of ``reset`` as Gymnasium takes it (a Python int), a Generator, or None.

    numpy ints are ints and a ``numpy.random.Generator`` is used as it is (as the PettingZoo env
    and the simulator take them); the vector env (``num_envs``) also takes one seed per
    sub-environment, as Gymnasium's vector envs do: the list seeds the one simulator stream they
    share (same list, same episodes), so all must be ints (or all None: no seed)."""
    if seed is None or isinstance(seed, np.random.Generator):
        return seed
    if num_envs is not None and isinstance(seed, (list, tuple, np.ndarray)):
        seeds = seed.tolist() if isinstance(seed, np.ndarray) else list(seed)
        if not isinstance(seeds, list) or len(seeds) != num_envs:
            raise SimError(
                f"seed={seed!r} is not one seed per sub-environment: give a list of {num_envs} "
                "ints, one int, a numpy Generator or None."
            )
        if all(x is None for x in seeds):
            return None
        for i, x in enumerate(seeds):
            if x is None:
                raise SimError(
                    f"seed[{i}]=None among ints ({seed!r}): the sub-environments share one "
                    "simulator stream; give an int for every one, or seed=None."
                )
            check_seed(f"seed[{i}]", x, error=SimError)
        return np.random.default_rng(np.random.SeedSequence([int(x) for x in seeds]))
    return check_seed("seed", seed, error=SimError)


def _reset_sim(env: gym.Env | VectorEnv, seed: int | np.random.Generator | None) -> None:
    """Reset the simulator of ``env`` after ``super().reset(seed=...)`` with the int ``seed``
    (else None; a Generator becomes the env's ``np_random`` here): it draws from its own
    generator, seeded from the env's ``np_random`` at the first reset and at every seeded one."""
    if isinstance(seed, np.random.Generator):
        env.np_random = seed
    env.sim.reset(env.np_random if seed is not None or not hasattr(env, "_seeded") else None)
    env._seeded = True


def _as_array(value: object) -> NDArray | None:
    """``numpy.asarray(value)``, or None for what numpy cannot make an array of (ragged)."""
    try:
        return np.asarray(value)
    except (ValueError, TypeError):
        return None


class _TimeLimitSpec:
    """``spec.max_episode_steps`` set to the env's own time limit (``max_cycles``): the env
    truncates itself, so ``gymnasium.make`` gives it a spec without one and adds no
    ``TimeLimit`` wrapper; libraries that read the episode length from the spec find it."""

    _sim: Any
    _spec = None

    @property
    def spec(self):
        return self._spec

    @spec.setter
    def spec(self, value) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=int(self._sim.max_cycles))
        self._spec = value


class UAVThreatEnv(_TimeLimitSpec, SimAdapter, gym.Env):
    """One UAV flies from the origin to the target across a map of latent threats (paper §3, §8).

    ## Action Space
    ``Discrete(D)``, D = ``grid.max_degree``: action k moves to ``grid.neighbors[cell, k]``.
    Moves off the grid or into a cell of belief P(S) = 1 are masked (``"action_mask"`` and
    :meth:`action_masks`); a masked move leaves the UAV in its cell, exposed again, with
    ``info["invalid_move"] = True``. An action outside the space or of the wrong type raises.
    ``kinematics="turn-limited"``: ``Discrete(3)`` relative to the heading (0 left by one
    direction step, 1 straight, 2 right), no hovering; a masked move or a dead end loses the
    UAV (``info["crashed"]``, terminated), unless ``masked_turns="replace"``, which flies a
    legal move instead (straight, else left, else right; not into a dead end if it can) and
    sets ``info["invalid_move"]``; see
    :mod:`uavthreat_env.sim`.

    ## Observation Space
    ``action_mask="obs"`` (default): ``Dict({"observation": Box, "action_mask": Box(0, 1, (D,),
    int8)})``; ``action_mask="info"``: the plain ``Box`` (what ``FlattenObservation`` and SB3's
    MLP policies take) and the mask in ``info["action_mask"]``. ``observation="grid"``
    is a (5, rows, cols) float32 image (belief P(S), own cell, teammates (none), target, the
    identity: a plane of ones), ``observation="local"`` a k x k belief window plus the relative
    target vector and the identity,
    ``observation="egocentric"`` the whole map re-centred on the UAV, a (6, 2 rows - 1,
    2 cols - 1) image with an ``outside`` channel marking the padding; under turn-limited
    kinematics all three also one-hot encode the heading (:mod:`.observations`).

    ## Rewards
    The weighted terms of ``SimConfig.reward_weights``; by default +1 on reaching the target,
    ``-step_cost`` per step. ``info["reward_<term>"]`` has each term's value.

    ## Episode End
    Terminated when the UAV reaches the target or is neutralised (P(S_i) of Eq. 2 per entered
    cell, the origin included; threats drawn once per episode); truncated after ``max_cycles``
    steps (``spec.max_episode_steps``). A UAV lost in the origin at reset is reported terminated
    by the first step. ``step`` after the end warns, as Gymnasium's envs do, and changes nothing
    (reward 0, the same flags); ``step`` before ``reset`` raises.
    ``info`` has ``reached``, ``neutralised``, ``detected``, ``exposure``, ``invalid_move``,
    ``crashed``, ``heading``, ``report``, the reward terms ``reward_arrival``,
    ``reward_step_cost``, ``reward_progress``, ``reward_exposure`` and, with ``action_mask="info"``,
    ``action_mask``.

    ## Arguments
    ``scenario`` (Scenario or registered name), ``config`` (a
    :class:`~uavthreat_env.config.SimConfig`), ``render_mode`` (``"human"``, ``"rgb_array"``,
    ``"ansi"``), ``show_truth``, ``scenario_kwargs``, ``action_mask`` (``"obs"`` or ``"info"``),
    ``masked_turns`` (``"crash"`` or ``"replace"``),
    and as keywords any field of ``SimConfig``
    overriding ``config``'s (``max_cycles``, ``observation``, ``local_size``,
    ``reward_weights`` (e.g. ``{"step_cost": 0.01}``), ``threat_speed``, ``report_every``,
    ``report_p_detect``,
    ``report_p_false_alarm``, ``sensor_radius``, ``sensor_p_detect``, ``sensor_p_false_alarm``,
    ``kinematics``, ``initial_heading``, ...; ``n_uavs`` must be 1).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    # The options both adapters take, spelt out in each constructor so that each env's signature
    # documents itself (the PettingZoo one adds its own among them).
    def __init__(
        self,
        scenario: Scenario | str = "paper",
        *,
        config: SimConfig | None = None,
        render_mode: str | None = None,
        show_truth: bool = False,
        scenario_kwargs: dict[str, Any] | None = None,
        action_mask: str = "obs",
        masked_turns: str = "crash",
        **options: Any,
    ) -> None:
        sim = make_adapter_sim(scenario, 1, config, options, scenario_kwargs, show_truth, n_uavs=1)
        self._setup(sim, show_truth, action_mask, masked_turns)
        self._setup_renderer(render_mode, self.metadata["render_fps"])
        self.observation_space = self._uav_space()
        self.action_space = spaces.Discrete(self._sim.n_actions)
        self._one = np.zeros(1, dtype=np.int64)
        self._advance = np.ones(1, dtype=bool)
        self._trail: list[int] = []
        self._mask = np.ones(self._sim.n_actions, dtype=np.int8)
        self._has_reset = False
        self._end = (False, False)  # (terminated, truncated) of the step that ended the episode
        self._warned_after_end = False

    def _get_obs(self) -> dict[str, NDArray] | NDArray:
        obs, mask = self._observe(self._one, self._one)
        self._mask = mask[0]
        if self.action_mask == "info":
            return obs[0]
        return {"observation": obs[0], "action_mask": mask[0]}

    def _get_info(
        self, invalid: NDArray | None = None, report: bool = False, terms: NDArray | None = None
    ) -> dict[str, Any]:
        masks = self._mask[None].copy() if self.action_mask == "info" else None
        info = uav_infos(self._sim, [0], [0], invalid, report, terms, masks)[0]
        del info["active"]  # one UAV: the episode's end says when it stops flying
        return info

    def action_masks(self) -> NDArray[np.bool_]:
        """Legal moves now, (D,) bool (the interface of sb3-contrib's MaskablePPO)."""
        return self._mask.astype(bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_reset_options(options)
        seed = _check_gym_seed(seed)  # gymnasium's own check raises a plain Error
        super().reset(seed=seed if isinstance(seed, int) else None)
        _reset_sim(self, seed)
        self._has_reset = True
        self._warned_after_end = False
        self._trail = [int(self._sim.position[0, 0])]
        obs = self._get_obs()
        info = self._get_info(report=bool(self._sim.map_id[0] != 0))
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        if not self._has_reset:
            raise SimError("step() was called before reset(): call env.reset(seed=...) first.")
        a = check_action("the UAV", action, self.action_space.n)
        if self._sim.done[0]:
            return self._step_after_end()
        acts = np.full((1, 1), a, dtype=np.int64)
        if self._replace_turns:
            replaced = replace_masked_turns(
                self._sim, acts, self._mask[None, None], self._sim.active
            )
        res = self._sim.step_trusted(acts, self._advance)
        invalid = res.invalid_move
        if self._replace_turns and replaced.any():
            invalid = invalid | replaced
        if not self._sim.crashed[0, 0]:
            self._trail.append(int(self._sim.position[0, 0]))
        obs = self._get_obs()
        info = self._get_info(invalid, bool(res.report[0]), res.reward_terms)
        if self.render_mode == "human":
            self.render()
        term, trunc = bool(res.terminated[0, 0]), bool(res.truncated[0, 0])
        if term or trunc:
            self._end = (term, trunc)
        return obs, float(res.reward[0, 0]), term, trunc, info

    def _step_after_end(self):
        """A step after the episode ended, as Gymnasium's own envs take it (CartPole): a
        warning (once per episode), then nothing changes: the same observation and flags,
        reward 0."""
        if not self._warned_after_end:
            gym.logger.warn(
                "You are calling 'step()' even though this environment has already returned "
                "terminated = True or truncated = True: call 'reset()' first; the step changes "
                "nothing (reward 0)."
            )
            self._warned_after_end = True
        return self._get_obs(), 0.0, self._end[0], self._end[1], self._get_info()

    def render(self):
        return self._renderer.frame(self._sim, 0, [self._trail])

    def close(self) -> None:
        self._renderer.close()


class UAVThreatVectorEnv(_TimeLimitSpec, SimAdapter, VectorEnv):
    """``num_envs`` single-UAV episodes stepped together by one :class:`BatchSim` (B = num_envs).

    Same spaces, rewards and endings as :class:`UAVThreatEnv` (``action_mask="obs"`` or
    ``"info"`` as there). ``autoreset_mode`` (declared in ``metadata["autoreset_mode"]``, all of
    Gymnasium's :class:`~gymnasium.vector.AutoresetMode`):

    * ``NEXT_STEP`` (Gymnasium's default): the step after an episode ends resets it and ignores
      its action (reward 0, not terminated, the reset observation);
    * ``SAME_STEP``: finished episodes are reset in the same step; their last observation is in
      ``infos["final_obs"]`` and their info in ``infos["final_info"]`` (TorchRL's ``GymWrapper``
      reads them);
    * ``DISABLED``: nothing resets by itself; ``reset(options={"reset_mask": m})`` resets the
      sub-environments where the (num_envs,) bool ``m`` is True (a finished episode stepped
      before then holds still: reward 0, no flags).

    ``reset_mask`` works in every mode. ``reset(seed=...)`` takes an int, a numpy Generator or,
    as Gymnasium's vector envs, a list of ``num_envs`` ints; the sub-environments share one
    simulator stream, which the list seeds as a whole (same list, same episodes).
    ``max_episode_steps`` (Gymnasium's keyword, which ``make_vec`` passes) is ``max_cycles``.
    ``infos`` holds arrays per key with the boolean
    ``"_key"`` masks (after a masked reset, True only for the reset sub-environments);
    the reward terms are ``infos["reward_<term>"]`` (num_envs,) arrays with their masks, as
    Gymnasium's ``SyncVectorEnv`` gives the single env's (and TorchRL's ``GymWrapper`` reads
    them). ``config`` and the keyword
    options as in :class:`UAVThreatEnv`. ``render_mode="rgb_array"`` renders every
    sub-environment (a tuple of frames, each the single env's: the map, the UAV and its trail).
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Scenario | str = "paper",
        *,
        config: SimConfig | None = None,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        scenario_kwargs: dict[str, Any] | None = None,
        show_truth: bool = False,
        action_mask: str = "obs",
        masked_turns: str = "crash",
        max_episode_steps: int | None = None,
        **options: Any,
    ) -> None:
        if max_episode_steps is not None:  # Gymnasium's name, passed by make_vec(spec)
            steps = check_int("max_episode_steps", max_episode_steps, 1, error=SimError)
            if options.get("max_cycles", steps) != steps:
                raise SimError(
                    f"max_episode_steps={max_episode_steps!r} and max_cycles="
                    f"{options['max_cycles']!r} differ: give one time limit."
                )
            options["max_cycles"] = steps
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode={render_mode!r} is not supported by the vector env: use None or 'rgb_array'."
            )
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode={autoreset_mode!r} is not supported: use AutoresetMode.NEXT_STEP, "
                "SAME_STEP or DISABLED."
            ) from None
        self.autoreset_mode = mode
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": 4, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.num_envs = check_int(
            "num_envs", num_envs, 1, hint="give the number of sub-environments"
        )
        sim = make_adapter_sim(
            scenario, self.num_envs, config, options, scenario_kwargs, show_truth,
            n_uavs=1, size_name="num_envs",
        )  # fmt: skip
        self._setup(sim, show_truth, action_mask, masked_turns)
        self.single_observation_space = self._uav_space()
        self.single_action_space = spaces.Discrete(self._sim.n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._episodes = np.arange(self.num_envs, dtype=np.int64)
        self._uavs = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._all = np.ones(self.num_envs, dtype=bool)
        self._mask = np.ones((self.num_envs, self._sim.n_actions), dtype=np.int8)
        self._has_reset = False
        # each sub-environment's trail, drawn as UAVThreatEnv draws its own (rgb_array only)
        self._trails: list[list[int]] | None = [] if render_mode == "rgb_array" else None

    def _restart_trails(self, which: NDArray[np.bool_] | None = None) -> None:
        """Start the trails of the sub-environments ``which`` (default all) at their cells."""
        if self._trails is None:
            return
        cells = self._sim.position[:, 0]
        if which is None:
            self._trails = [[int(c)] for c in cells]
        else:
            for b in np.flatnonzero(which):
                self._trails[b] = [int(cells[b])]

    def _extend_trails(self, moved: NDArray[np.bool_]) -> None:
        """Add the cell of each sub-environment that flew this step (``moved``) and was not
        lost to a crash, as :meth:`UAVThreatEnv.step` does."""
        if self._trails is None:
            return
        cells = self._sim.position[:, 0]
        for b in np.flatnonzero(moved & ~self._sim.crashed[:, 0]):
            self._trails[b].append(int(cells[b]))

    def _get_obs(self) -> dict[str, NDArray] | NDArray:
        obs, mask = self._observe(self._episodes, self._uavs)
        self._mask = mask
        if self.action_mask == "info":
            return obs
        return {"observation": obs, "action_mask": mask}

    def _get_info(self, invalid=None, report=None, terms=None, which=None) -> dict[str, Any]:
        """The info arrays; ``which`` (B,) bool: the sub-environments they are for (default all)."""
        s = self._sim
        B = self.num_envs
        if terms is None:
            terms = np.zeros((len(REWARD_TERMS), B, 1))
        info = {
            "reached": s.arrived[:, 0].copy(),
            "neutralised": s.neutralised[:, 0].copy(),
            "detected": s.detected[:, 0].copy(),
            "exposure": s.exposure[:, 0].copy(),
            "invalid_move": np.zeros(B, dtype=bool) if invalid is None else invalid.copy(),
            "crashed": s.crashed[:, 0].copy(),
            "heading": s.heading[:, 0].copy(),
            "report": np.zeros(B, dtype=bool) if report is None else report.copy(),
        }
        info.update((key, terms[t, :, 0].copy()) for t, key in enumerate(REWARD_TERM_KEYS))
        if self.action_mask == "info":
            info["action_mask"] = self._mask.copy()
        present = np.ones(B, dtype=bool) if which is None else which
        for key in list(info):
            info["_" + key] = present.copy()
        return info

    def action_masks(self) -> NDArray[np.bool_]:
        """Legal moves now, (num_envs, D) bool (the interface of sb3-contrib's MaskablePPO)."""
        return self._mask.astype(bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every sub-environment, or with ``options={"reset_mask": m}`` those where the
        (num_envs,) bool array ``m`` is True (the others keep their state and observation)."""
        options = check_reset_options(options, ("reset_mask",))
        seed = _check_gym_seed(seed, self.num_envs)
        mask = None
        if "reset_mask" in options:
            mask = _as_array(options["reset_mask"])
            if mask is None or mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise SimError(
                    f"options['reset_mask']={options['reset_mask']!r} is not a "
                    f"({self.num_envs},) bool numpy array: give one (True: reset that "
                    "sub-environment)."
                )
            if seed is not None:
                raise SimError(
                    f"seed={seed!r} with options['reset_mask']: the sub-environments share one "
                    "simulator stream; seed a full reset (no reset_mask) instead."
                )
            if not self._has_reset:
                raise SimError(
                    "reset(options={'reset_mask': ...}) before the first full reset(): call "
                    "env.reset(seed=...) first."
                )
        super().reset(seed=seed if isinstance(seed, int) else None)
        if mask is not None:
            self._sim.reset_episodes(mask.copy())
            self._autoreset[mask] = False
            self._restart_trails(mask)
            obs = self._get_obs()
            return obs, self._get_info(report=self._sim.map_id != 0, which=mask.copy())
        _reset_sim(self, seed)
        self._has_reset = True
        self._autoreset[:] = False
        self._restart_trails()
        obs = self._get_obs()
        return obs, self._get_info(report=self._sim.map_id != 0)

    def step(self, actions):
        if not self._has_reset:
            raise SimError("step() was called before reset(): call env.reset(seed=...) first.")
        a = _as_array(actions)
        if a is None or a.shape != (self.num_envs,) or a.dtype.kind not in "iu":
            what = "a ragged sequence" if a is None else f"shape {a.shape} and dtype {a.dtype}"
            raise SimError(
                f"actions has {what}: give ({self.num_envs},) int actions "
                f"in [0, {self.single_action_space.n})."
            )
        given, a = a, a.astype(np.int64).reshape(self.num_envs, 1)  # uint64 >= 2**63 wraps < 0
        sim = self._sim
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            sim.reset_episodes(self._autoreset.copy())
            self._restart_trails(self._autoreset)
            advance = ~self._autoreset
        else:
            advance = self._all
        check = advance[:, None] & sim.active
        bad = check & ((a < 0) | (a >= sim.n_actions))
        if bad.any():
            b = int(np.argwhere(bad)[0, 0])
            raise SimError(
                f"actions[{b}]={int(given[b])} is outside Discrete({sim.n_actions}): give an int in range."
            )
        a = np.ascontiguousarray(np.where(sim.active, a, 0))
        if self._replace_turns:
            replaced = replace_masked_turns(
                sim, a, self._mask[:, None], sim.active & advance[:, None]
            )
        moved = None if self._trails is None else advance & ~sim.done
        res = sim.step_trusted(a, advance)
        if moved is not None:
            self._extend_trails(moved)
        invalid = res.invalid_move[:, 0]
        if self._replace_turns and replaced.any():
            invalid = invalid | replaced[:, 0]
        rewards = res.reward[:, 0].copy()
        term = res.terminated[:, 0].copy()
        trunc = res.truncated[:, 0].copy()
        obs = self._get_obs()
        infos = self._get_info(invalid, res.report, res.reward_terms)
        done = term | trunc
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for b in np.flatnonzero(done):
                    final_obs[b] = (
                        obs[b].copy()
                        if isinstance(obs, np.ndarray)
                        else {k: v[b].copy() for k, v in obs.items()}
                    )
                infos["final_obs"] = final_obs
                infos["_final_obs"] = done.copy()
                # as Gymnasium's SyncVectorEnv: final_info's "_key" masks mark the ended ones
                infos["final_info"] = {
                    k: done.copy() if k.startswith("_") else v.copy()
                    for k, v in infos.items()
                    if k not in ("final_obs", "_final_obs")
                }
                infos["_final_info"] = done.copy()
                sim.reset_episodes(done)
                self._restart_trails(done)
                obs = self._get_obs()
                fresh = self._get_info()
                for key, value in fresh.items():  # the reset episodes report their reset info
                    if not key.startswith("_"):
                        infos[key][done] = value[done]
        elif self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
        return obs, rewards, term, trunc, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        s = self._sim
        return tuple(
            _render.rgb_frame(
                scene_of(s, b),
                [self._trails[b]] if self._trails else None,
                s.true_threats(b) if self.show_truth else None,
            )
            for b in range(self.num_envs)
        )
