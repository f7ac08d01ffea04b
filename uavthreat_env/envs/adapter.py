"""What every adapter of :class:`~uavthreat_env.sim.BatchSim` shares: option and action checks,
the interop options, the set-up of the simulator and the observation builder
(:class:`SimAdapter`), the info dicts of one episode's UAVs, and rendering of one episode.

The PettingZoo, Gymnasium and TorchRL adapters import this module and never each other, so the
Gymnasium env does not pull in PettingZoo.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..config import REWARD_TERMS, SimConfig
from ..observations import ObservationBuilder, observation_box, observation_space
from ..scenario import Scenario
from ..sim import BatchSim, SimError, resolve_scenario
from ..validation import check_bool, check_choice, is_int
from . import render

__all__ = [
    "RENDER_MODES",
    "FINISHED_AGENTS",
    "ACTION_MASKS",
    "MASKED_TURNS",
    "REWARD_TERM_KEYS",
    "UnknownAgentError",
    "check_scenario_kwargs",
    "check_reset_options",
    "check_action",
    "replace_masked_turns",
    "make_adapter_sim",
    "SimAdapter",
    "uav_infos",
    "scene_of",
    "EpisodeRenderer",
]

RENDER_MODES = ("human", "rgb_array", "ansi")
#: ``finished_agents=``: ``"remove"`` (finished UAVs leave ``env.agents``) or ``"pad"`` (the
#: agent set is fixed for the episode; finished UAVs observe zeros until it ends).
FINISHED_AGENTS = ("remove", "pad")
#: ``action_mask=``: ``"obs"`` (in the Dict observation) or ``"info"`` (plain Box observation,
#: mask in ``info["action_mask"]``).
ACTION_MASKS = ("obs", "info")
#: ``masked_turns=`` (turn-limited kinematics): ``"crash"`` (the simulator's rule: a masked
#: relative move loses the UAV) or ``"replace"`` (the adapter flies a legal move instead, one
#: that does not enter a dead end if it can, :func:`replace_masked_turns`, and flags
#: ``invalid_move``), for policies that ignore the mask.
MASKED_TURNS = ("crash", "replace")
#: The legal moves that replace a masked one under ``masked_turns="replace"``, in order.
TURN_PREFERENCE = (1, 0, 2)  # straight, left, right
#: The info keys of the reward terms, in REWARD_TERMS order: one number each (not a nested
#: dict), which every library takes as an info value (TorchRL makes a tensor of each).
REWARD_TERM_KEYS = tuple("reward_" + name for name in REWARD_TERMS)


class UnknownAgentError(SimError, KeyError):
    """An agent name that is not one of ``possible_agents``: a ValueError and a KeyError
    (PettingZoo code catches KeyError for a missing agent)."""

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return str(self.args[0]) if self.args else ""


def check_scenario_kwargs(scenario_kwargs: object) -> dict[str, Any]:
    """``scenario_kwargs`` as a dict (``None`` -> ``{}``), else a SimError naming it."""
    if scenario_kwargs is None:
        return {}
    if not isinstance(scenario_kwargs, dict) or not all(
        isinstance(k, str) for k in scenario_kwargs
    ):
        raise SimError(
            f"scenario_kwargs={scenario_kwargs!r} is not a dict of keyword arguments: give "
            "{name: value} parameters of the named scenario, or None."
        )
    return scenario_kwargs


def check_reset_options(options: object, known: tuple[str, ...] | None = None) -> Mapping[str, Any]:
    """``options`` of ``reset`` as a mapping (None -> empty); a SimError naming it when it is
    not a mapping.

    Keys the env does not read are ignored, as PettingZoo's and Gymnasium's own environments do
    (PettingZoo's ``api_test`` resets with ``options={"options": 1}``), unless ``known`` lists
    the keys the env reads: then any other key is refused, naming it. The vector env does so
    because it reads ``reset_mask``, and a misspelt ``reset_msk`` would reset every
    sub-environment instead of the masked ones. (Gymnasium's ``SyncVectorEnv`` takes
    ``reset_mask`` out of the options before it resets its sub-environments.)"""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise SimError(
            f"options={options!r} is not a dict: give None or a dict"
            + (f" (this env reads {', '.join(map(repr, known))})." if known else ".")
        )
    unknown = [k for k in options if known is not None and k not in known]
    if unknown:
        raise SimError(
            f"options={{{unknown[0]!r}: ...}} is not a reset option of this env: it reads "
            f"{', '.join(map(repr, known))}; leave the key out or fix its spelling."
        )
    return options


def check_action(agent: str, action: object, n_actions: int) -> int:
    """An action as an int in [0, n_actions); :class:`SimError` naming the agent otherwise."""
    if type(action) is int and 0 <= action < n_actions:  # the common case, checked first
        return action
    if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        action = action.item()
    if not is_int(action):
        raise SimError(
            f"action {action!r} for {agent} has type {type(action).__name__}: give an int action in [0, {n_actions})."
        )
    if not 0 <= int(action) < n_actions:
        raise SimError(
            f"action {int(action)} for {agent} is outside Discrete({n_actions}): give an int in [0, {n_actions})."
        )
    return int(action)


def replace_masked_turns(
    sim: BatchSim, actions: NDArray[np.int64], masks: NDArray, active: NDArray[np.bool_]
) -> NDArray[np.bool_]:
    """Replace, in place, the masked relative moves of the active UAVs (``masked_turns=
    "replace"``); return where that happened.

    ``actions`` (B, m) relative actions in range, C-contiguous; ``masks`` (B, m, 3), nonzero =
    legal; ``active`` (B, m). The replacement is the first legal move of
    :data:`TURN_PREFERENCE` that does not enter a dead end (a cell with no legal move on, which
    the simulator loses the UAV in), else the first legal one; a UAV with no legal move keeps
    its action, and the simulator loses it.
    """
    legal = masks != 0
    todo = active & ~np.take_along_axis(legal, actions[..., None], -1)[..., 0]
    replaced = np.zeros(actions.shape, dtype=bool)
    if not todo.any():
        return replaced
    nb = sim.neighbors
    D = nb.shape[1]
    for b, u in np.argwhere(todo):
        ps = sim.belief_p_kill_of(int(b))
        cell, heading = sim.position[b, u], sim.heading[b, u]
        choice = None
        for k in TURN_PREFERENCE:
            if not legal[b, u, k]:
                continue
            if choice is None:
                choice = k  # legal, if perhaps into a dead end
            h = (heading + 1 - k) % D
            onward = nb[nb[cell, h], [(h + 1) % D, h, (h - 1) % D]]  # its moves from there
            if ((onward >= 0) & (ps[onward] < 1.0)).any():  # (ps[-1] is masked out)
                choice = k
                break
        if choice is not None:
            actions[b, u] = choice
            replaced[b, u] = True
    return replaced


def make_adapter_sim(
    scenario: Scenario | str,
    n_envs: int,
    config: SimConfig | None,
    options: dict[str, Any],
    scenario_kwargs: dict[str, Any] | None,
    show_truth: object = False,
    *,
    n_uavs: int | None = None,
    reward_terms: bool = True,
    seed: int | None = None,
    size_name: str = "n_envs",
) -> BatchSim:
    """The simulator under an adapter, the scenario resolved once, here.

    ``config`` with the keyword ``options`` (fields of :class:`SimConfig`) over it;
    ``show_truth`` (a bool) draws the whole threat field at reset (the same distribution), so
    frames can show it; ``n_uavs=1`` refuses a team (the single-UAV Gymnasium envs); a SimError
    about the batch size names it ``size_name``, the adapter's own argument (e.g. ``num_envs``).
    """
    show_truth = check_bool("show_truth", show_truth, error=SimError)
    cfg = SimConfig.build(config, **options)
    if n_uavs is not None and cfg.n_uavs not in (None, n_uavs):
        raise SimError(
            f"n_uavs={cfg.n_uavs!r}: the Gymnasium envs fly one UAV; use "
            "uavthreat_env.parallel_env for teams."
        )
    if show_truth:
        cfg = cfg.replace(draw_all_threats=True)
    sc = resolve_scenario(scenario, **check_scenario_kwargs(scenario_kwargs))
    try:
        return BatchSim(sc, n_envs, n_uavs, config=cfg, reward_terms=reward_terms, seed=seed)
    except SimError as exc:
        if size_name == "n_envs":
            raise
        raise SimError(str(exc).replace("n_envs=", f"{size_name}=", 1)) from None


class SimAdapter:
    """The set-up the Gymnasium and PettingZoo adapters share (a mixin): the simulator of
    :func:`make_adapter_sim`, the checked options ``show_truth``, ``action_mask``,
    ``masked_turns`` and ``render_mode``, the attributes read from the simulator's
    configuration (``config``, ``scenario``, ``observation_kind``, ``local_size``,
    ``kinematics``), the :class:`~uavthreat_env.observations.ObservationBuilder` of its UAVs and
    the renderer."""

    _sim: BatchSim

    def _setup(
        self,
        sim: BatchSim,
        show_truth: object,
        action_mask: object,
        masked_turns: object = "crash",
        states: int = 0,
    ) -> None:
        """``states``: global states the adapter builds (its state space; checked with the
        observations against ``MAX_OBSERVATION_BYTES`` before any space is made)."""
        self._sim = sim
        self.show_truth = bool(show_truth)  # checked by make_adapter_sim
        self.action_mask = str(
            check_choice("action_mask", action_mask, ACTION_MASKS, error=SimError)
        )
        self.masked_turns = str(
            check_choice("masked_turns", masked_turns, MASKED_TURNS, error=SimError)
        )
        #: whether actions go through :func:`replace_masked_turns` (turn-limited only: free
        #: kinematics keep a UAV whose move is masked in its cell)
        self._replace_turns = self.masked_turns == "replace" and sim.turn_limited
        self.config = sim.config
        self.scenario = sim.scenario
        self.observation_kind, self.local_size = self.config.observation, self.config.local_size
        self.kinematics = sim.kinematics
        self._observe = ObservationBuilder(
            sim, self.observation_kind, self.local_size, states=states
        )

    def _setup_renderer(self, render_mode: str | None, fps: int) -> None:
        """``render_mode`` (None or one of :data:`RENDER_MODES`) and the episode renderer."""
        if render_mode is not None:
            check_choice("render_mode", render_mode, RENDER_MODES)
        self.render_mode = render_mode
        self._renderer = EpisodeRenderer(render_mode, fps, self.show_truth)

    def _uav_space(self):
        """One UAV's observation space: the Dict with the mask, or (``action_mask="info"``)
        the Box."""
        make = observation_space if self.action_mask == "obs" else observation_box
        return make(self.observation_kind, self._sim.grid, self.local_size, self.kinematics)

    @property
    def sim(self) -> BatchSim:
        """The simulator under the environment."""
        return self._sim


def uav_infos(
    sim: BatchSim,
    keys: Sequence[Any],
    ids: Sequence[int],
    invalid: NDArray[np.bool_] | None = None,
    report: bool = False,
    terms: NDArray[np.float64] | None = None,
    masks: NDArray[np.int8] | None = None,
) -> dict[Any, dict[str, Any]]:
    """``{keys[j]: info}``: the info dict of UAV ``ids[j]`` of episode 0 (the adapters of one
    episode) for every j.

    Keys ``active``, ``reached``, ``neutralised``, ``detected``, ``exposure``,
    ``invalid_move`` (``invalid`` (1, m), the step's; default none), ``crashed``, ``heading``,
    ``report``, then the reward terms of ``terms`` (T, 1, m) (default zeros, at reset):
    :data:`REWARD_TERM_KEYS` (``reward_arrival``, ...); and
    ``action_mask`` ``masks[j]`` if ``masks`` (N, A) is given.
    """
    m = sim.n_uavs
    # one conversion per array, not per UAV and key (this runs every step)
    active, arrived = sim.active.tolist()[0], sim.arrived.tolist()[0]
    neutralised, detected = sim.neutralised.tolist()[0], sim.detected.tolist()[0]
    exposure, crashed = sim.exposure.tolist()[0], sim.crashed.tolist()[0]
    heading = sim.heading.tolist()[0]
    invalid_l = [False] * m if invalid is None else invalid.tolist()[0]
    if terms is None:
        terms_l = [[0.0] * len(REWARD_TERMS)] * m  # read only
    else:
        terms_l = terms[:, 0].T.tolist()  # (m, T)
    # zip without strict=: a keyword argument makes each zip() call take twice as long, and
    # the terms' rows have len(REWARD_TERMS) values by construction
    infos = {}
    for j, u in enumerate(ids):
        infos[keys[j]] = info = {
            "active": active[u],
            "reached": arrived[u],
            "neutralised": neutralised[u],
            "detected": detected[u],
            "exposure": exposure[u],
            "invalid_move": invalid_l[u],
            "crashed": crashed[u],
            "heading": heading[u],
            "report": report,
        }
        info.update(zip(REWARD_TERM_KEYS, terms_l[u]))  # noqa: B905
    if masks is not None:
        for j, key in enumerate(keys):
            infos[key]["action_mask"] = masks[j]
    return infos


def scene_of(sim: BatchSim, b: int) -> render.Scene:
    """What episode ``b`` of ``sim`` shows now: its belief map and UAVs."""
    return render.Scene(
        sim.grid, sim.belief_p_kill_of(b), sim.position[b], sim.active[b], sim.target, sim.origin
    )


class EpisodeRenderer:
    """Frames of one episode of a :class:`BatchSim` in a render mode (``None``, ``"rgb_array"``,
    ``"ansi"`` or ``"human"``), and the human window that shows them."""

    def __init__(self, render_mode: str | None, fps: int, show_truth: bool) -> None:
        self.render_mode = render_mode
        self.fps = fps
        self.show_truth = show_truth
        self._window: render.HumanWindow | None = None

    def frame(self, sim: BatchSim, b: int, trails: Sequence[Sequence[int]] | None):
        """The mode's frame of episode ``b`` (``human`` shows it and returns None); a warning and
        None without a render mode, as Gymnasium's environments do."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn(
                "render() called without a render_mode: pass render_mode= to the constructor."
            )
            return None
        if self.render_mode == "ansi":
            return render.ansi_frame(scene_of(sim, b))
        threats = sim.true_threats(b) if self.show_truth else None
        frame = render.rgb_frame(scene_of(sim, b), trails, threats)
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = render.HumanWindow(fps=self.fps)
        self._window.show(frame)
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None
