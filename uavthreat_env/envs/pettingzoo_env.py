"""The PettingZoo environment: m UAVs on a threat probability map.

A thin adapter over the one simulation core, :class:`uavthreat_env.sim.BatchSim` with one
episode (B = 1): it maps agent names ``uav_0 .. uav_{m-1}`` to UAV indices, validates actions
and fills the PettingZoo dicts. The dynamics, rewards and endings are the simulator's; see
:mod:`uavthreat_env.sim` for the model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.spaces import Discrete
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from ..config import SimConfig
from ..observations import global_state, state_space
from ..scenario import Scenario
from ..sim import SimError
from ..validation import check_bool, check_choice, check_int
from .adapter import (
    FINISHED_AGENTS,
    RENDER_MODES,
    SimAdapter,
    UnknownAgentError,
    check_action,
    check_reset_options,
    make_adapter_sim,
    replace_masked_turns,
    uav_infos,
)

__all__ = [
    "UAVThreatParallelEnv",
    "UAVThreatAECEnv",
    "parallel_env",
    "env",
]


class UAVThreatParallelEnv(SimAdapter, ParallelEnv):
    """UAVs fly from the origin to the target across a map of latent threats (paper §3, §7, §8).

    ## Action Space
    ``Discrete(D)`` per agent, D = ``grid.max_degree`` (8 on the §8 square grid with oblique
    moves, 4 or 6 otherwise): action k moves to ``grid.neighbors[cell, k]``, direction k at
    heading ``k * 360° / D`` counter-clockwise from east. Moves off the grid or into a cell of
    belief P(S) = 1 are masked (``"action_mask"``); a masked move taken anyway leaves the UAV in
    its cell, exposed again, with ``info["invalid_move"] = True``. An action outside the space
    or of the wrong type raises ``ValueError``. Actions for agents that are not in
    ``env.agents`` (finished) are ignored, as PettingZoo's conversions do, so libraries that send
    one action per agent every step work (``strict_actions=True`` raises instead).

    ``kinematics="turn-limited"`` (a fixed-wing UAV): ``Discrete(3)``, relative to the
    UAV's heading: 0 turn left by one direction step (45° on square-8, 60° on hex, 90° on
    square-4), 1 straight, 2 turn right; no hovering. The heading starts at ``initial_heading``
    (default: the direction nearest the bearing of the target). A masked relative move taken
    anyway, or entering a cell from which no relative move is legal, loses the UAV
    (``info["crashed"]``, terminated); see :mod:`uavthreat_env.sim`. ``masked_turns="replace"``
    (for policies that ignore the mask, such as PettingZoo's ``max_cycles_test``) flies a legal
    move instead of a masked one (straight, else left, else right, avoiding a move into a dead
    end when another legal one does not enter one) and sets ``info["invalid_move"]``.

    ## Observation Space
    ``action_mask="obs"`` (default, as PettingZoo's classic envs, TorchRL and Tianshou read it):
    ``Dict({"observation": Box, "action_mask": Box(0, 1, (D,), int8)})``; ``action_mask="info"``
    (as SB3, SuperSuit and AgileRL read it): the plain ``Box`` and the mask in
    ``info[agent]["action_mask"]``. The mask is in one place only. ``observation="grid"``:
    a (5, rows, cols) float32 image of the belief P(S), own cell, active teammates, target and
    the agent identity ``(i + 1) / m``; ``observation="local"``: a k x k window of the belief
    P(S) around the UAV (off-grid = 1), the relative target vector and the identity,
    ``k * k + 3`` float32; ``observation="egocentric"``: the whole
    map re-centred on the UAV, a (6, 2 rows - 1, 2 cols - 1) image (hex: 2 cols columns) whose
    centre is the UAV's cell and whose ``outside`` channel marks the padding (see
    :mod:`uavthreat_env.observations`).
    ``state()`` is a (2 + m, rows, cols) global image for centralised training. Under
    turn-limited kinematics the observation also one-hot encodes the heading (D more ``grid``
    channels, or D more ``local`` values) and the mask has 3 entries.

    ## Rewards
    The sum of the weighted terms of ``SimConfig.reward_weights`` (:mod:`uavthreat_env.config`),
    by default the mission reward alone: ``reward="individual"``: +1 to a UAV that reaches the
    target; ``"team"``: every UAV still flying gets the number of the team's arrivals of the
    step; ``"at_least_k"``: every UAV still flying gets 1 at the step at which the k-th UAV
    arrives. Every active UAV pays ``step_cost`` per step; ``progress`` and ``exposure`` are
    shaping terms (0 by default). ``info[agent]["reward_<term>"]`` has each term's value.

    ## Episode End
    A UAV is terminated when it reaches the target or is neutralised (detected with P(D|E) or
    P(D|~E) on entering a cell, then neutralised with P(S|D): P(S_i) of Eq. 2 per entry, the
    origin included; threat presence is drawn once per episode and shared by all UAVs). All
    UAVs still flying are truncated after ``max_cycles`` steps. ``finished_agents="remove"``
    (default): finished agents leave ``env.agents`` at the step that reports their end.
    ``finished_agents="pad"`` (fixed agent set, as SuperSuit's vector env, TorchRL and Tianshou
    need): every agent stays in ``env.agents`` until the episode ends; a finished UAV observes
    zeros, gets reward 0, its mask allows exactly action 0, which is ignored, and the
    terminations or truncations of all agents are raised together at the episode's last step
    (each agent gets the one that ended its own flight). ``info[agent]`` has ``active`` (still
    flying), ``reached``, ``neutralised``, ``detected`` (ever), ``exposure`` (-log of the Eq. 3
    survival so far under the belief), ``invalid_move``, ``crashed`` (turn-limited only: lost),
    ``heading`` (direction index), ``report`` (a map report, scripted event, fused loss or
    sensor reading changed the belief this step), ``reward_arrival``, ``reward_step_cost``, ``reward_progress``, ``reward_exposure``
    (the terms of this step, floats summing to the reward: one number per key, which every
    library takes as an info value) and, with
    ``action_mask="info"``, ``action_mask``.

    ## Arguments
    ``scenario`` (Scenario or registered name: ``"paper"``, ``"random-areas"``, ``"tiny"``),
    ``config`` (a :class:`~uavthreat_env.config.SimConfig`), ``render_mode`` (``"human"``,
    ``"rgb_array"``, ``"ansi"``), ``show_truth`` (draw the true threats in ``rgb_array``
    frames), ``scenario_kwargs`` (parameters of a named scenario), ``finished_agents``
    (``"remove"`` or ``"pad"``), ``action_mask`` (``"obs"`` or ``"info"``), ``strict_actions``
    (raise on actions for agents not in ``env.agents``), ``masked_turns`` (``"crash"``, default,
    or ``"replace"``: turn-limited kinematics), and as keywords any field of
    ``SimConfig``, overriding ``config``'s: ``n_uavs`` (default the scenario's), ``max_cycles``
    (default the scenario's time limit), ``observation`` (``"grid"``, ``"local"`` or ``"egocentric"``),
    ``local_size`` (odd k), ``reward``, ``k``, ``reward_weights`` (e.g.
    ``{"step_cost": 0.01}``), ``progress_potential``, ``gamma``, ``threat_speed``,
    ``launch_interval``, ``draw_all_threats``, ``loss_evidence``, ``report_every``,
    ``report_p_detect``, ``report_p_false_alarm``, ``sensor_radius`` (the UAVs' own sensor
    [cells], 0: off), ``sensor_p_detect``, ``sensor_p_false_alarm``, ``kinematics`` (``"free"`` or
    ``"turn-limited"``), ``initial_heading`` (direction index).
    """

    metadata = {
        "name": "uavthreat_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 4,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Scenario | str = "paper",
        *,
        config: SimConfig | None = None,
        render_mode: str | None = None,
        show_truth: bool = False,
        scenario_kwargs: dict[str, Any] | None = None,
        finished_agents: str = "remove",
        action_mask: str = "obs",
        strict_actions: bool = False,
        masked_turns: str = "crash",
        **options: Any,
    ) -> None:
        self.finished_agents = str(
            check_choice("finished_agents", finished_agents, FINISHED_AGENTS, error=SimError)
        )
        self._pad = self.finished_agents == "pad"
        self.strict_actions = check_bool("strict_actions", strict_actions, error=SimError)
        sim = make_adapter_sim(scenario, 1, config, options, scenario_kwargs, show_truth)
        self._setup(sim, show_truth, action_mask, masked_turns, states=1)
        self._setup_renderer(render_mode, self.metadata["render_fps"])
        self.max_cycles = self._sim.max_cycles  # settable; read at every reset
        m = self._sim.n_uavs
        self.possible_agents = [f"uav_{i}" for i in range(m)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        # one space object per agent, returned by every call (PettingZoo's API test checks identity)
        self._obs_spaces = {a: self._uav_space() for a in self.possible_agents}
        self._act_spaces = {a: Discrete(self._sim.n_actions) for a in self.possible_agents}
        self.state_space = state_space(self.scenario.grid, m)
        self._trails: list[list[int]] = [[] for _ in range(m)]
        self._last_report = False
        self._advance = np.ones(1, dtype=bool)
        self._has_reset = False
        # UAVs whose end the env has reported, and how each ended (pad mode reports them late)
        self._finished = np.zeros(m, dtype=bool)
        self._ended_term = np.zeros(m, dtype=bool)
        self._ended_trunc = np.zeros(m, dtype=bool)
        # what every step reuses: the query arrays, the agent lists, the action block
        self._m = m
        self._n_actions = self._sim.n_actions
        self._all_uavs = np.arange(m, dtype=np.int64)
        self._all_ids = list(range(m))
        # the agents of the last step, their UAV ids (list and array) and set: they change only
        # when a UAV finishes
        self._live = (list(self.possible_agents), self._all_ids, self._all_uavs, None)
        self._episode_zeros = [np.zeros(n, dtype=np.int64) for n in range(m + 1)]
        self._no_actions = np.zeros((1, m), dtype=np.int64)
        self._pad_mask = np.zeros(self._n_actions, dtype=np.int8)
        self._pad_mask[0] = 1  # a finished UAV's one allowed (and ignored) action
        self._mask_of = np.ones((m, self._n_actions), dtype=np.int8)  # masked_turns="replace"

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str):
        return self._obs_spaces[self._known_agent(agent)]

    def action_space(self, agent: str):
        return self._act_spaces[self._known_agent(agent)]

    def _known_agent(self, agent: object) -> str:
        if not isinstance(agent, str) or agent not in self._act_spaces:
            raise UnknownAgentError(
                f"agent={agent!r} is not one of possible_agents {self.possible_agents}."
            )
        return agent

    # ------------------------------------------------------------------ helpers
    def _get_obs(
        self, agents: list[str], uavs: NDArray[np.int64]
    ) -> tuple[dict[str, Any], NDArray[np.int8]]:
        """The observations of ``agents`` (their UAVs ``uavs``), and their masks."""
        obs, mask = self._observe(self._episode_zeros[len(agents)], uavs)
        if self._replace_turns:
            self._mask_of[uavs] = mask
        if self._pad:  # finished UAVs observe zeros and may take only action 0
            gone = self._finished[uavs]
            if gone.any():
                obs[gone] = 0.0
                mask[gone] = self._pad_mask
        out = {}
        if self.action_mask == "info":
            for j, agent in enumerate(agents):
                out[agent] = obs[j]
        else:
            for j, agent in enumerate(agents):
                out[agent] = {"observation": obs[j], "action_mask": mask[j]}
        return out, mask

    def _get_info(
        self,
        agents: list[str],
        ids: list[int],
        mask: NDArray[np.int8],
        invalid: NDArray[np.bool_] | None = None,
        report: bool = False,
        terms: NDArray[np.float64] | None = None,
    ) -> dict[str, dict[str, Any]]:
        """The infos of ``agents`` (UAVs ``ids``); ``terms``: the step's reward terms."""
        masks = mask if self.action_mask == "info" else None
        return uav_infos(self._sim, agents, ids, invalid, report, terms, masks)

    def _cache_live(self, live: list[str]) -> tuple:
        """``(live, ids, uavs, live_set)``: the agents ``live``, their UAV ids as a list and an
        array and their set (None: every agent), kept for the steps until a UAV finishes."""
        names = self.agent_name_mapping
        ids = [names[ag] for ag in live]
        every = len(ids) == self._m
        uavs = self._all_uavs if every else np.array(ids, dtype=np.int64)
        self._live = (live[:], ids, uavs, None if every else set(live))
        return self._live

    def _actions(
        self, actions: dict[str, Any], live: list[str], live_set: set[str] | None
    ) -> NDArray[np.int64]:
        """The (1, m) int64 actions of ``actions`` for the agents ``live`` (``live_set``: their
        set, None when every agent is live), checked; finished UAVs get 0."""
        names = self.agent_name_mapping
        n_act = self._n_actions
        a = self._no_actions.copy()
        row = a[0]
        n_given = 0
        for agent, action in actions.items():
            u = names.get(agent)
            if u is None:
                raise SimError(
                    f"actions has an unknown agent {agent!r}: agents are {self.possible_agents}."
                )
            if live_set is None or agent in live_set:
                if type(action) is not int or not 0 <= action < n_act:
                    action = check_action(agent, action, n_act)
                row[u] = action
                n_given += 1
            elif self.strict_actions:
                raise SimError(
                    f"{agent} is not active (finished or not reset): give actions only for env.agents={live}."
                )
        if n_given < len(live):
            missing = [ag for ag in live if ag not in actions]
            raise SimError(
                f"actions has no entry for {missing}: give one action for every agent in env.agents."
            )
        if self._pad:
            row[self._finished] = 0  # a finished UAV's action is ignored
        return a

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` seeds the simulator (same seed, same episode). The env
        reads no ``options`` (a dict or None; its keys are ignored, as PettingZoo's envs do)."""
        check_reset_options(options)
        self._sim.max_cycles = check_int(
            "max_cycles",
            self.max_cycles,
            1,
            hint="give the mission time limit in steps",
            error=SimError,
        )
        self._sim.reset(seed)
        self._has_reset = True
        self.agents = self.possible_agents[:]
        self._finished[:] = False
        self._ended_term[:] = False
        self._ended_trunc[:] = False
        self._trails = [[int(c)] for c in self._sim.position[0]]
        self._last_report = bool(self._sim.map_id[0] != 0)
        obs, mask = self._get_obs(self.agents, self._all_uavs)
        infos = self._get_info(self.agents, self._all_ids, mask, report=self._last_report)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(self, actions: dict[str, Any]):
        """Move every agent in ``env.agents`` by its action (a dict with one entry per agent).

        Entries for agents not in ``env.agents`` are ignored (``strict_actions=True``: raise).
        """
        live = self.agents
        if not isinstance(actions, dict):
            raise SimError(
                f"actions={actions!r} is not a dict: give {{agent: int direction}} for {live}."
            )
        if not self._has_reset:
            raise SimError("step() was called before reset(): call env.reset(seed=...) first.")
        cached = self._live
        if live != cached[0]:
            cached = self._cache_live(live)
        _, ids, uavs, live_set = cached
        acts = self._actions(actions, live, live_set)
        if self._replace_turns:
            replaced = replace_masked_turns(self._sim, acts, self._mask_of[None], self._sim.active)
        res = self._sim.step_trusted(acts, self._advance)
        invalid = res.invalid_move
        if self._replace_turns and replaced.any():
            invalid = invalid | replaced
        if self.render_mode is not None:
            for u in ids:
                if not self._sim.crashed[0, u]:  # a lost UAV left no further trail
                    self._trails[u].append(int(self._sim.position[0, u]))
        self._last_report = res.report.tolist()[0]
        if self._pad:
            rew_now, term_now, trunc_now = self._pad_flags(res)
        else:
            rew_now, term_now, trunc_now = res.reward, res.terminated, res.truncated
        obs, mask = self._get_obs(live, uavs)
        infos = self._get_info(live, ids, mask, invalid, self._last_report, res.reward_terms)
        rew, term, trunc = rew_now.tolist()[0], term_now.tolist()[0], trunc_now.tolist()[0]
        rewards, terminations, truncations = {}, {}, {}
        for ag, u in zip(live, ids):  # noqa: B905 - one id per agent (strict= slows zip)
            rewards[ag], terminations[ag], truncations[ag] = rew[u], term[u], trunc[u]
        if True in term or True in trunc:
            self.agents = [ag for ag, u in zip(live, ids, strict=True) if not (term[u] or trunc[u])]
        else:
            self.agents = live[:]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _pad_flags(self, res) -> tuple[NDArray, NDArray, NDArray]:
        """Pad mode's (1, m) rewards, terminations and truncations of a step: no reward after a
        UAV's end, and every flag raised together at the episode's last step (each agent gets
        the one that ended its own flight)."""
        finished = self._finished
        rew = np.where(finished, 0.0, res.reward)
        self._ended_term |= res.terminated[0] & ~finished
        self._ended_trunc |= res.truncated[0] & ~finished
        finished |= res.terminated[0] | res.truncated[0]
        if self._sim.done[0]:
            return rew, self._ended_term[None], self._ended_trunc[None]
        none = np.zeros((1, self._m), dtype=bool)
        return rew, none, none

    def state(self) -> NDArray[np.float32]:
        return global_state(self._sim, 0)

    def render(self):
        """``rgb_array``: uint8 (H, W, 3); ``ansi``: a string; ``human``: a matplotlib window."""
        return self._renderer.frame(self._sim, 0, self._trails)

    def close(self) -> None:
        self._renderer.close()

    def __str__(self) -> str:
        return f"UAVThreatParallelEnv({self.scenario.name}, n_uavs={self._sim.n_uavs})"


def parallel_env(**kwargs: Any) -> UAVThreatParallelEnv:
    """The PettingZoo ``ParallelEnv``; keyword arguments as :class:`UAVThreatParallelEnv`."""
    return UAVThreatParallelEnv(**kwargs)


class UAVThreatAECEnv(parallel_to_aec_wrapper):
    """The AEC version of :class:`UAVThreatParallelEnv` (PettingZoo's ``parallel_to_aec``
    conversion) that checks each action at the ``step`` that receives it.

    The conversion only stores actions until the last agent of the cycle has acted, so a bad
    action would surface at another agent's step; here ``step`` raises a ``ValueError`` naming
    the agent for an action outside the space or of the wrong type and for ``None`` given to a
    live agent. A finished agent's dead step takes ``None`` (PettingZoo's convention) or any
    action, which is ignored (TorchRL's AEC wrapper sends an int), as the ParallelEnv ignores
    actions for finished agents; with ``strict_actions=True`` only ``None``.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None and self.env.strict_actions:
                raise SimError(
                    f"action {action!r} for {agent}, which is finished: give None (PettingZoo's "
                    "dead step; strict_actions=True refuses any other)."
                )
            action = None
        else:
            if action is None:
                raise SimError(
                    f"action None for {agent}, which is still flying: give an int in "
                    f"[0, {self.env.sim.n_actions}) (None is only for finished agents)."
                )
            action = check_action(agent, action, self.env.sim.n_actions)
        super().step(action)


class _OrderedAEC(OrderEnforcingWrapper):
    """PettingZoo's order checks, with a ``ValueError`` (not a bare assertion) for a step
    before reset."""

    def __init__(self, env_: UAVThreatAECEnv) -> None:
        super().__init__(env_)
        self.reset_called = False

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        super().reset(seed=seed, options=options)
        self.reset_called = True

    def step(self, action: Any) -> None:
        if not self.reset_called:
            raise SimError("step() was called before reset(): call env.reset(seed=...) first.")
        super().step(action)


def env(**kwargs: Any):
    """The AEC version of :func:`parallel_env`: :class:`UAVThreatAECEnv` in PettingZoo's
    ``OrderEnforcingWrapper`` (as ``parallel_to_aec`` builds it; ``aec_to_parallel`` unwraps it)."""
    return _OrderedAEC(UAVThreatAECEnv(parallel_env(**kwargs)))
