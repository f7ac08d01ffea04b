"""The named agents of the benchmark: baselines, the reference and the training recipes.

``random``       uniformly random legal moves (:class:`baselines.agents.RandomPolicy`), seeded.
``greedy``       :class:`GreedyPolicy`: the safest neighbour that brings the UAV closer to the
                 target (no planning).
``reference``    the Bellman-Ford planner (:class:`baselines.reference.ReferencePolicy`, Eq. 6,
                 §7 team strategy): the normaliser of the scores.
``ppo``, ``maskable-ppo``, ``dqn``
                 stable-baselines3 on the ``local`` observation (the defaults of
                 :mod:`baselines.training.trainer`).
``bc``, ``dagger``, ``bc+ppo``
                 imitation of the planner (:mod:`baselines.training.learners`) on the ``local``
                 observation, an MLP.
``dagger-vin``   the map-wide policy: DAgger into the ``planner-vin`` network on the ``grid``
                 observation (the whole map).

A trained agent is trained by :func:`baselines.training.trainer.train` for the task's budget on its
training maps, with the run's seed, and is then flown with its most probable action.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.training.train_config import TrainConfig
from uavthreat.rlbench.suites import Task
from uavthreat_env.grid import Grid

__all__ = [
    "AGENTS",
    "BASELINE_AGENTS",
    "TRAINED_AGENTS",
    "GreedyPolicy",
    "train_config",
    "agent_observation",
]

#: Agents that need no training (``reference-optimize``: the reference with §9's ``optimize``
#: team at the start, the second reference of the k-of-m team tasks).
BASELINE_AGENTS = ("random", "greedy", "reference", "reference-optimize")
#: Training recipes: agent name -> TrainConfig fields.
TRAINED_AGENTS: dict[str, dict[str, Any]] = {
    "ppo": {"algo": "ppo"},
    "maskable-ppo": {"algo": "maskable-ppo"},
    "dqn": {"algo": "dqn"},
    "bc": {"algo": "bc"},
    "dagger": {"algo": "dagger"},
    "bc+ppo": {"algo": "bc+ppo"},
    "dagger-vin": {"algo": "dagger", "policy": "planner-vin", "observation": "grid"},
}
#: Every named agent, in the leaderboard's order of recipes.
AGENTS = (*BASELINE_AGENTS, *TRAINED_AGENTS)


def agent_observation(agent: str) -> str:
    """The observation an agent flies with (``grid`` for the planners and map-wide policies)."""
    if agent in BASELINE_AGENTS:
        return "grid"
    return TRAINED_AGENTS[agent].get("observation", "local")


def train_config(agent: str, task: Task, seed: int) -> TrainConfig:
    """The :class:`TrainConfig` of training ``agent`` on ``task`` with ``seed``.

    The task's budget is the run's ``timesteps``; the learning curve is evaluated four times
    on the validation maps (10 episodes each). DQN starts learning after a fifth of the
    budget at most (its default 5000 steps would be all of a small budget).
    """
    recipe = dict(TRAINED_AGENTS[agent])
    hp: dict[str, Any] = {}
    if recipe["algo"] == "dqn":
        hp = {"learning_starts": min(5_000, task.budget // 5), "buffer_size": 50_000}
    return TrainConfig(
        **recipe,
        **task.sim_options(),
        scenario=task.scenario,
        scenario_kwargs=dict(task.scenario_kwargs),
        timesteps=task.budget,
        seed=seed,
        train_seeds=task.train_seeds,
        eval_seeds=task.val_seeds,
        eval_every=max(1, task.budget // 4),
        eval_episodes=10,
        hyperparameters=hp,
    )


class GreedyPolicy:
    """The safest neighbour that brings the UAV closer to the target (a one-step baseline).

    Reads the ``grid`` observation (belief P(S), own cell, target; heading planes under
    turn-limited kinematics): among the legal moves whose cell is nearer the target (centre
    distance) it takes the one of least P(S), ties to the nearer cell; if no legal move comes
    nearer, the nearest legal cell. Every UAV decides for itself (not a team policy).

    Parameters
    ----------
    grid : Grid
        The map's grid (the observation image does not say whether it is hexagonal).
    """

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self._centers = grid.centers
        self._neighbors = grid.neighbors

    def predict(self, observation: Any, deterministic: bool = True, **_: Any):
        image = np.asarray(observation["observation"])
        mask = np.asarray(observation["action_mask"], dtype=bool)
        cell = int(np.argmax(image[1].reshape(-1)))
        target = int(np.argmax(image[3].reshape(-1)))
        belief = image[0].reshape(-1)
        d = self.grid.max_degree
        if mask.size == d:  # free kinematics: action k flies direction k
            directions = np.arange(d)
        else:  # turn-limited: action a after heading h flies direction h + 1 - a
            h = int(np.argmax(image[4 : 4 + d, 0, 0]))
            directions = (h + 1 - np.arange(mask.size)) % d
        here = np.linalg.norm(self._centers[cell] - self._centers[target])
        best, best_key = 0, None
        for a in np.flatnonzero(mask).tolist():
            nxt = int(self._neighbors[cell, directions[a]])
            if nxt < 0:
                continue
            dist = float(np.linalg.norm(self._centers[nxt] - self._centers[target]))
            closer = dist < here - 1e-9
            # closer moves first, then the least P(S), then the nearer cell
            key = (0 if closer else 1, float(belief[nxt]) if closer else 0.0, dist)
            if best_key is None or key < best_key:
                best, best_key = a, key
        return int(best), None

    def act_batch(self, observations: np.ndarray, masks: np.ndarray) -> np.ndarray:
        """(N,) moves of (N, C, rows, cols) ``grid`` observations: :meth:`predict`'s rule,
        row by row, in array operations (the lexicographic key, ties to the first action)."""
        obs = np.asarray(observations)
        legal = np.asarray(masks, dtype=bool)
        n, n_act = legal.shape
        flat = obs.reshape(n, obs.shape[1], -1)
        cell = flat[:, 1].argmax(axis=1)
        target = flat[:, 3].argmax(axis=1)
        d = self.grid.max_degree
        if n_act == d:
            directions = np.broadcast_to(np.arange(d), (n, d))
        else:
            h = obs[:, 4 : 4 + d, 0, 0].argmax(axis=1)
            directions = (h[:, None] + 1 - np.arange(n_act)) % d
        nxt = self._neighbors[cell[:, None], directions]  # (N, A), -1 off the grid
        ok = legal & (nxt >= 0)
        nxt = np.where(nxt >= 0, nxt, 0)
        goal = self._centers[target]
        here = np.sqrt(((self._centers[cell] - goal) ** 2).sum(axis=1))
        dist = np.sqrt(((self._centers[nxt] - goal[:, None]) ** 2).sum(axis=2))
        closer = dist < here[:, None] - 1e-9
        belief = np.take_along_axis(flat[:, 0], nxt, axis=1).astype(np.float64)
        keys = (np.where(closer, 0.0, 1.0), np.where(closer, belief, 0.0), dist)
        for key in keys:  # keep the rows' minima key by key
            k = np.where(ok, key, np.inf)
            ok &= k == k.min(axis=1, keepdims=True)
        return np.where(ok.any(axis=1), ok.argmax(axis=1), 0).astype(np.int64)
