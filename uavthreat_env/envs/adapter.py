"""What every adapter of :class:`~uavthreat_env.sim.BatchSim` shares: option and action checks,
the interop options, and rendering of one episode.

The PettingZoo, Gymnasium and TorchRL adapters import this module and never each other, so the
Gymnasium env does not pull in PettingZoo.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..sim import BatchSim, SimError
from ..validation import check_choice, is_int
from . import render

__all__ = [
    "RENDER_MODES",
    "FINISHED_AGENTS",
    "ACTION_MASKS",
    "UnknownAgentError",
    "check_interop_options",
    "check_scenario_kwargs",
    "check_action",
    "EpisodeRenderer",
]

RENDER_MODES = ("human", "rgb_array", "ansi")
#: ``finished_agents=``: ``"remove"`` (finished UAVs leave ``env.agents``) or ``"pad"`` (the
#: agent set is fixed for the episode; finished UAVs observe zeros until it ends).
FINISHED_AGENTS = ("remove", "pad")
#: ``action_mask=``: ``"obs"`` (in the Dict observation) or ``"info"`` (plain Box observation,
#: mask in ``info["action_mask"]``).
ACTION_MASKS = ("obs", "info")


def check_interop_options(finished_agents: object, action_mask: object) -> tuple[str, str]:
    """Validate the adapters' ``finished_agents`` and ``action_mask`` options; return them."""
    check_choice("finished_agents", finished_agents, FINISHED_AGENTS, error=SimError)
    check_choice("action_mask", action_mask, ACTION_MASKS, error=SimError)
    return str(finished_agents), str(action_mask)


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
        ps = sim.belief_p_kill_of(b)
        if self.render_mode == "ansi":
            return render.ansi_frame(
                sim.grid, ps, sim.position[b], sim.active[b], sim.target, sim.origin
            )
        threats = sim.true_threats(b) if self.show_truth else None
        frame = render.rgb_frame(
            sim.grid, ps, sim.position[b], sim.active[b], sim.target, sim.origin, trails, threats
        )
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
