"""``uavthreat train``: stable-baselines3 agents on the environment (issue 6).

One policy flies every UAV (parameter sharing) through :class:`baselines.sb3_vec.UAVVecEnv`, the
SB3 vector environment over the batched simulator. During training the agent is evaluated every
``eval_every`` steps through :func:`uavthreat_env.evaluation.evaluate_policy` (the same code that
evaluates the reference planner and the random policy), and the run writes to ``--out DIR``:

``config.json``      the :class:`TrainConfig` (``uavthreat evaluate`` rebuilds the env from it)
``model.zip``        the final model (``PPO.load`` / ``MaskablePPO.load`` / ``DQN.load``)
``checkpoints/``     ``model_<steps>_steps.zip`` every ``checkpoint_every`` steps
``progress.csv``     one row per evaluation: steps, wall time, steps/s, P(>= k) of the agent with
                     its 95 % Wilson interval, P(all), mean steps, the reference's P(>= k)
``learning_curve.png`` agent vs reference success against training steps

Default hyperparameters (:func:`default_hyperparameters`; chosen on ``tiny`` and the §8 map)
----------------------------------------------------------------------------------------------
PPO / MaskablePPO: ``n_steps=32`` per slot (16 episodes x m UAVs -> 512 m transitions per
rollout: frequent updates matter more than long rollouts on these sparse-reward missions),
``batch_size=256``, ``n_epochs=10``, ``learning_rate=1e-3``, ``gamma=0.99`` (the mission reward
is +1 on arrival; a discount close to 1 keeps the agent from trading survival for a shorter
path: with gamma = 0.99 a path 10 moves shorter is worth 10 % of risk), ``gae_lambda=0.95``,
``ent_coef=0.01``, ``clip_range=0.2``. DQN: ``learning_rate=5e-4``, ``buffer_size=100_000``,
``learning_starts=5_000``, ``batch_size=128``, ``train_freq=1`` (vector step),
``gradient_steps=1``, ``target_update_interval=2_000``, ``exploration_fraction=0.3``,
``exploration_final_eps=0.05``, same gamma.
Networks: ``observation="local"`` (default; a 7x7 belief window + target vector, the same size
on every map) -> an MLP ``[64, 64]``; ``observation="grid"`` (the (4, rows, cols) image) ->
:class:`GridCNN` (two 3x3 convolutions, the second with stride 2, then a 128-unit layer) and
the same heads. Reward shaping: ``progress_reward=0.5``, a potential-based term (Ng et al.
1999, Phi = 0.5 (1 - moves-to-target / moves-from-origin), Phi = 0 once terminated) that
leaves the optimal policies of the mission reward unchanged and lets the agent find the target
at all (a random walk reaches it in 0.2 % of the episodes on ``tiny``).
Risk cost: ``exposure_cost=1.0``, a dense reward ``-log(1 - P(S_j))`` per entered cell j (the
Eq. 6 link weight on the belief). Without it the agent maximises the *discounted* success
gamma^L P(arrive) and takes risk for shorter paths (measured on the §8 map: a 30-move path with
P = 0.86 instead of the 58-move zero-risk detour of the reference, with gamma = 0.99; 37 moves
and P = 0.92 with gamma = 0.995), while larger discounts (0.999) did not learn at all within
300k steps (no time pressure: the agent loiters). With the risk cost the return is the
planner's objective (Eq. 5) plus the arrival bonus, and gamma = 0.99 learns fast.

Evaluation: by default the agent's most probable action (SB3's ``deterministic=True``);
``--stochastic-eval`` samples its distribution instead (seeded, reproducible). Measured on the
§8 map with 3 UAVs and ``at_least_k``: team policies that reach the target in nearly every
training rollout can cycle forever when made deterministic (the UAVs share one observation
and so one argmax), while their sampled versions arrive (benchmarks/bench_rl.py).

Random maps: ``--scenario random-areas --train-seeds 0:10000 --eval-seeds 100000:100100`` flies
a fresh map per training episode and evaluates on held-out maps (the ranges must not overlap).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from uavthreat_env.evaluation import MissionReport, evaluate_policy
from uavthreat_env.sim import REWARD_MODES

from .cli_common import (
    add_set_argument,
    parse_set,
    positive_int,
    prepare_out_dir,
    write_csv,
    write_json,
)
from .sb3_vec import UAVVecEnv, UAVVecMonitor, check_map_seeds

__all__ = [
    "ALGOS",
    "TrainConfig",
    "TrainResult",
    "default_hyperparameters",
    "make_vec_env",
    "make_model",
    "train",
    "load_agent",
    "SB3Policy",
    "RandomPolicy",
    "reference_policy",
    "evaluate_agent",
    "combine_reports",
    "add_parser",
    "run",
]

ALGOS = ("ppo", "maskable-ppo", "dqn")
CONFIG_NAME = "config.json"
MODEL_NAME = "model.zip"


# =============================================================================== config
def default_hyperparameters(algo: str, observation: str = "local") -> dict[str, Any]:
    """The documented defaults (module doc) of ``algo``, as keyword arguments of the SB3 class."""
    if algo in ("ppo", "maskable-ppo"):
        hp: dict[str, Any] = dict(
            n_steps=32,
            batch_size=256,
            n_epochs=10,
            learning_rate=1e-3,
            gamma=0.99,
            gae_lambda=0.95,
            ent_coef=0.01,
            clip_range=0.2,
        )
    elif algo == "dqn":
        hp = dict(
            learning_rate=5e-4,
            buffer_size=100_000,
            learning_starts=5_000,
            batch_size=128,
            train_freq=1,
            gradient_steps=1,
            target_update_interval=2_000,
            exploration_fraction=0.3,
            exploration_final_eps=0.05,
            gamma=0.99,
        )
    else:
        raise ValueError(f"algo={algo!r} is unknown: use one of {ALGOS}.")
    return hp


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs; saved as ``config.json`` next to the model.

    ``scenario`` is a registered name; ``scenario_kwargs`` its parameters. ``train_seeds``
    (lo, hi) flies a fresh map per episode (the scenario's factory takes ``seed``) and
    ``eval_seeds`` (lo, hi) are the held-out maps of the evaluations (disjoint ranges).
    ``hyperparameters`` override :func:`default_hyperparameters`.
    """

    algo: str = "ppo"
    scenario: str = "paper"
    scenario_kwargs: dict[str, Any] = field(default_factory=dict)
    n_uavs: int = 1
    observation: str = "local"
    local_size: int = 7
    reward: str = "individual"
    k: int = 1
    step_cost: float = 0.0
    progress_reward: float = 0.5
    progress: str = "hops"
    exposure_cost: float = 1.0
    max_cycles: int | None = None
    timesteps: int = 300_000
    seed: int = 0
    n_episodes: int = 16
    train_seeds: tuple[int, int] | None = None
    eval_seeds: tuple[int, int] | None = None
    eval_every: int = 50_000
    eval_episodes: int = 100
    checkpoint_every: int | None = None
    eval_deterministic: bool = True
    hyperparameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo={self.algo!r} is unknown: use one of {ALGOS}.")
        if self.observation not in ("local", "grid"):
            raise ValueError(
                f"observation={self.observation!r} is unknown: use 'local' (MLP) or 'grid' (CNN)."
            )
        if self.reward not in REWARD_MODES:
            raise ValueError(f"reward={self.reward!r} is unknown: use one of {REWARD_MODES}.")
        for name in ("n_uavs", "k", "timesteps", "n_episodes", "eval_every", "eval_episodes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}={v!r} must be an int >= 1.")
        if self.k > self.n_uavs:
            raise ValueError(f"k={self.k} exceeds n_uavs={self.n_uavs}: give k <= n_uavs.")
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or self.seed < 0
        ):
            raise ValueError(f"seed={self.seed!r} must be an int >= 0.")
        tr = check_map_seeds(self.train_seeds, "train_seeds")
        ev = check_map_seeds(self.eval_seeds, "eval_seeds")
        object.__setattr__(self, "train_seeds", tr)
        object.__setattr__(self, "eval_seeds", ev)
        if (tr is None) != (ev is None):
            raise ValueError(
                f"train_seeds={tr} and eval_seeds={ev}: give both (random maps, held-out "
                "evaluation maps) or neither (one fixed map)."
            )
        if tr is not None and ev is not None and tr[0] < ev[1] and ev[0] < tr[1]:
            raise ValueError(
                f"train_seeds={tr} and eval_seeds={ev} overlap: held-out maps must not be "
                "trained on; give disjoint ranges."
            )
        if tr is not None and "seed" in self.scenario_kwargs:
            raise ValueError(
                "scenario_kwargs has 'seed' and train_seeds is set: the maps' seeds come from "
                "the seed ranges; drop --set seed=..."
            )
        unknown = set(self.hyperparameters) - set(default_hyperparameters(self.algo))
        extra_ok = {"net_arch", "features_dim", "max_grad_norm", "vf_coef"}
        if unknown - extra_ok:
            raise ValueError(
                f"hyperparameters {sorted(unknown - extra_ok)} are not known for {self.algo}: use "
                f"{sorted(set(default_hyperparameters(self.algo)) | extra_ok)}."
            )

    @property
    def hp(self) -> dict[str, Any]:
        """Defaults updated by :attr:`hyperparameters`."""
        return {**default_hyperparameters(self.algo, self.observation), **self.hyperparameters}

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["train_seeds"] = list(self.train_seeds) if self.train_seeds else None
        d["eval_seeds"] = list(self.eval_seeds) if self.eval_seeds else None
        return {"format": "uavthreat-train-config", "version": 1, **d}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        data = {k: v for k, v in data.items() if k not in ("format", "version")}
        for key in ("train_seeds", "eval_seeds"):
            if data.get(key) is not None:
                data[key] = tuple(data[key])
        try:
            return cls(**data)
        except TypeError as exc:
            raise ValueError(f"config has unknown or missing fields: {exc}") from None

    def env_kwargs(self, observation: str | None = None) -> dict[str, Any]:
        """Keyword arguments of ``uavthreat_env.parallel_env`` for the evaluation env."""
        return dict(
            n_uavs=self.n_uavs,
            observation=observation or self.observation,
            local_size=self.local_size,
            reward=self.reward,
            k=self.k,
            step_cost=self.step_cost,
            max_cycles=self.max_cycles,
        )


# =========================================================================== env, model
def make_vec_env(config: TrainConfig, seed: int | None = None) -> UAVVecMonitor:
    """The training env: :class:`UAVVecMonitor` over :class:`UAVVecEnv` for ``config``."""
    venv = UAVVecEnv(
        config.scenario,
        n_episodes=config.n_episodes,
        n_uavs=config.n_uavs,
        observation=config.observation,
        local_size=config.local_size,
        reward=config.reward,
        k=config.k,
        step_cost=config.step_cost,
        max_cycles=config.max_cycles,
        map_seeds=config.train_seeds,
        scenario_kwargs=config.scenario_kwargs,
        progress_reward=config.progress_reward,
        progress=config.progress,
        exposure_cost=config.exposure_cost,
        gamma=float(config.hp["gamma"]),
        seed=config.seed if seed is None else seed,
    )
    return UAVVecMonitor(venv)


def _grid_cnn_class():
    import torch
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class GridCNN(BaseFeaturesExtractor):
        """A small CNN for the (4, rows, cols) ``grid`` observation (SB3's NatureCNN needs
        images of at least 36x36): conv 3x3 (32) -> conv 3x3 stride 2 (64) -> linear."""

        def __init__(self, observation_space, features_dim: int = 128) -> None:
            super().__init__(observation_space, features_dim)
            c = observation_space.shape[0]
            self.cnn = torch.nn.Sequential(
                torch.nn.Conv2d(c, 32, 3, padding=1),
                torch.nn.ReLU(),
                torch.nn.Conv2d(32, 64, 3, stride=2, padding=1),
                torch.nn.ReLU(),
                torch.nn.Flatten(),
            )
            with torch.no_grad():
                n = self.cnn(torch.zeros(1, *observation_space.shape)).shape[1]
            self.linear = torch.nn.Sequential(torch.nn.Linear(n, features_dim), torch.nn.ReLU())

        def forward(self, obs):
            return self.linear(self.cnn(obs))

    return GridCNN


def _algo_class(algo: str):
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    if algo == "maskable-ppo":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    if algo == "dqn":
        from stable_baselines3 import DQN

        return DQN
    raise ValueError(f"algo={algo!r} is unknown: use one of {ALGOS}.")


def make_model(config: TrainConfig, env: Any):
    """A fresh SB3 model of ``config.algo`` on ``env`` with the configured hyperparameters."""
    hp = config.hp
    net_arch = hp.pop("net_arch", [64, 64])
    features_dim = hp.pop("features_dim", 128)
    policy_kwargs: dict[str, Any] = {"net_arch": net_arch}
    if config.observation == "grid":
        policy_kwargs.update(
            features_extractor_class=_grid_cnn_class(),
            features_extractor_kwargs={"features_dim": features_dim},
            normalize_images=False,
        )
    cls = _algo_class(config.algo)
    return cls(
        "MlpPolicy",
        env,
        seed=config.seed,
        device="cpu",
        verbose=0,
        policy_kwargs=policy_kwargs,
        **hp,
    )


# ============================================================================= policies
class SB3Policy:
    """A trained SB3 model as a team policy of :func:`evaluate_policy` (parameter sharing).

    ``predict`` takes the ParallelEnv's ``{agent: {"observation", "action_mask"}}`` and returns
    ``{agent: action}``: one batched forward pass for the whole team. MaskablePPO gets the
    masks; the other algorithms act on the observation alone (as in training).

    ``deterministic=True`` (SB3's usual evaluation) takes the most probable action;
    ``deterministic=False`` samples the policy's action distribution (PPO, MaskablePPO) with
    this object's own ``numpy.random.Generator`` (``seed``), so a stochastic evaluation is
    reproducible without touching torch's global generator. The policy's own setting wins over
    the ``deterministic`` keyword that :func:`evaluate_policy` passes.
    """

    team_policy = True

    def __init__(self, model: Any, deterministic: bool = True, seed: int | None = 0) -> None:
        self.model = model
        self.deterministic = bool(deterministic)
        self.rng = np.random.default_rng(seed)
        self._masked = type(model).__name__ == "MaskablePPO"
        self._sampled = not self.deterministic and hasattr(model.policy, "get_distribution")

    def predict(self, observation: Any, deterministic: bool | None = None, **_: Any):
        single = "observation" in observation
        obs_dict = {"_": observation} if single else observation
        agents = list(obs_dict)
        obs = np.stack([np.asarray(obs_dict[a]["observation"]) for a in agents])
        masks = None
        if self._masked:
            masks = np.stack([np.asarray(obs_dict[a]["action_mask"], dtype=bool) for a in agents])
        if self._sampled:
            import torch

            with torch.no_grad():
                t = self.model.policy.obs_to_tensor(obs)[0]
                kw = {"action_masks": masks} if self._masked else {}
                dist = self.model.policy.get_distribution(t, **kw)
                probs = dist.distribution.probs.cpu().numpy().astype(np.float64)
            cum = np.cumsum(probs, axis=1)
            u = self.rng.random((len(agents), 1)) * cum[:, -1:]
            actions = np.minimum((cum < u).sum(axis=1), probs.shape[1] - 1)
        else:
            kw = {"action_masks": masks} if self._masked else {}
            actions, _ = self.model.predict(obs, deterministic=True, **kw)
        out = {a: int(x) for a, x in zip(agents, np.asarray(actions).reshape(-1), strict=True)}
        return (out["_"] if single else out), None


class RandomPolicy:
    """Uniformly random legal moves (from the observation's ``action_mask``), seeded."""

    def __init__(self, seed: int | None = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: Any, deterministic: bool = True, **_: Any):
        mask = np.asarray(observation["action_mask"], dtype=bool)
        legal = np.flatnonzero(mask)
        if legal.size == 0:
            return 0, None
        return int(self.rng.choice(legal)), None


def reference_policy():
    """The Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`, c = 0, Eq. 6)."""
    from .reference import ReferencePolicy

    return ReferencePolicy()


# =========================================================================== evaluation
def combine_reports(reports: list[MissionReport]) -> MissionReport:
    """Pool Monte Carlo / policy reports of the same team size (counts add up)."""
    if not reports:
        raise ValueError("reports is empty: give at least one MissionReport to combine.")
    m = reports[0].n_uavs
    if any(r.n_uavs != m for r in reports):
        raise ValueError("reports have different team sizes: combine reports of one mission.")
    n = sum(r.episodes for r in reports)
    counts = np.sum([r.counts for r in reports], axis=0)
    w = np.array([r.episodes for r in reports], dtype=np.float64) / n
    return MissionReport(
        counts / n,
        episodes=n,
        counts=counts,
        mean_flight_time=float(np.dot(w, [r.mean_flight_time for r in reports])),
        mean_exposure=float(np.dot(w, [r.mean_exposure for r in reports])),
        method=reports[0].method,
        seed=reports[0].seed,
    )


def evaluation_maps(config: TrainConfig, episodes: int) -> list[tuple[int | None, int]]:
    """``(map seed, episodes)`` pairs of an evaluation: the fixed map, or up to ``episodes``
    held-out maps from ``config.eval_seeds`` with the episodes spread evenly over them."""
    if config.eval_seeds is None:
        return [(None, episodes)]
    lo, hi = config.eval_seeds
    n_maps = min(episodes, hi - lo)
    base, extra = divmod(episodes, n_maps)
    return [(lo + i, base + (1 if i < extra else 0)) for i in range(n_maps)]


def evaluate_agent(
    policy: Any,
    config: TrainConfig,
    episodes: int,
    seed: int = 0,
    *,
    scenario: Any = None,
    observation: str | None = None,
    maps: list[tuple[int | None, int]] | None = None,
) -> MissionReport:
    """Evaluate ``policy`` on the mission of ``config`` through :func:`evaluate_policy`.

    ``scenario`` (a Scenario or a name) replaces the config's mission; otherwise the fixed map,
    or the held-out maps of ``config.eval_seeds`` (pooled). ``observation`` overrides the env's
    observation (``"grid"`` for the reference planner: the dynamics are the same). ``maps``
    gives the ``(map seed, episodes)`` pairs explicitly (default :func:`evaluation_maps`).
    """
    from uavthreat_env.sim import resolve_scenario

    kw = config.env_kwargs(observation)
    if scenario is not None:
        return evaluate_policy(scenario, policy, episodes, seed=seed, **kw)
    reports = []
    pairs = evaluation_maps(config, episodes) if maps is None else maps
    for i, (map_seed, n) in enumerate(pairs):
        params = dict(config.scenario_kwargs)
        if map_seed is not None:
            params["seed"] = map_seed
        sc = resolve_scenario(config.scenario, **params)
        if hasattr(policy, "reset"):
            policy.reset()
        reports.append(evaluate_policy(sc, policy, n, seed=seed + i, **kw))
    return combine_reports(reports) if len(reports) > 1 else reports[0]


# ============================================================================== training
@dataclass
class TrainResult:
    """What :func:`train` returns: the model, the log rows and the measured speed."""

    model: Any
    log: list[dict[str, Any]]
    steps_per_second: float
    out: FilePath | None


def _callback(config: TrainConfig, out: FilePath | None, progress: bool, log: list, t0: list):
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainCallback(BaseCallback):
        """Progress bar, periodic evaluation against the reference, checkpoints, CSV log."""

        def __init__(self) -> None:
            super().__init__()
            self.bar = None
            self.next_eval = config.eval_every
            ck = config.checkpoint_every or config.eval_every
            self.ck_every = ck
            self.next_ck = ck
            self.reference: MissionReport | None = None
            self.train_time = 0.0
            self.t_last = 0.0

        def _on_training_start(self) -> None:
            if progress:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=config.timesteps, desc=f"train {config.algo}", unit="step")
            self.t_last = time.perf_counter()

        def _evaluate(self) -> None:
            self.train_time += time.perf_counter() - self.t_last
            steps = int(self.num_timesteps)
            k = config.k if config.reward == "at_least_k" else 1
            policy = SB3Policy(self.model, deterministic=config.eval_deterministic, seed=12345)
            rep = evaluate_agent(policy, config, config.eval_episodes, seed=12345)
            if self.reference is None:
                self.reference = evaluate_agent(
                    reference_policy(), config, config.eval_episodes, seed=12345, observation="grid"
                )
            lo, hi = rep.interval(k)
            log.append(
                {
                    "timesteps": steps,
                    "train_seconds": round(self.train_time, 3),
                    "steps_per_second": round(steps / max(self.train_time, 1e-9), 1),
                    "k": k,
                    "agent_p_at_least_k": rep.p_at_least(k),
                    "agent_ci_low": lo,
                    "agent_ci_high": hi,
                    "agent_p_all": rep.p_all,
                    "agent_mean_steps": rep.mean_flight_time,
                    "reference_p_at_least_k": self.reference.p_at_least(k),
                    "reference_p_all": self.reference.p_all,
                    "episodes": rep.episodes,
                    # success of the UAV episodes of the last rollouts (stochastic policy)
                    "train_success": (
                        float(np.mean(self.model.ep_success_buffer))
                        if len(self.model.ep_success_buffer)
                        else float("nan")
                    ),
                }
            )
            if out is not None:
                write_csv(out / "progress.csv", log)
            if self.bar is not None:
                self.bar.set_postfix(
                    agent=f"{rep.p_at_least(k):.2f}", ref=f"{self.reference.p_at_least(k):.2f}"
                )
            self.t_last = time.perf_counter()

        def _on_step(self) -> bool:
            n = int(self.num_timesteps)
            if self.bar is not None:
                self.bar.update(n - self.bar.n)
            if out is not None and n >= self.next_ck:
                self.model.save(out / "checkpoints" / f"model_{n}_steps.zip")
                self.next_ck += self.ck_every
            if n >= self.next_eval:
                self._evaluate()
                self.next_eval += config.eval_every
            return True

        def _on_training_end(self) -> None:
            # learn() overshoots to a whole rollout: evaluate again only if none was that recent
            rollout = self.training_env.num_envs * int(getattr(self.model, "n_steps", 1))
            if not log or int(self.num_timesteps) - log[-1]["timesteps"] >= rollout:
                self._evaluate()
            else:
                self.train_time += time.perf_counter() - self.t_last
            t0[0] = self.train_time
            if self.bar is not None:
                self.bar.close()

    return TrainCallback()


def train(
    config: TrainConfig, out: str | os.PathLike | None = None, progress: bool = False
) -> TrainResult:
    """Train ``config.algo`` on ``config``'s mission; write the run to ``out`` (module doc).

    Returns the model, the evaluation log (one dict per evaluation, as ``progress.csv``) and the
    training speed [env steps/s] (wall time of ``learn`` without the evaluations).
    """
    import torch

    torch.set_num_threads(1)  # small networks: threads cost more than they give on 2 cores
    out_dir = prepare_out_dir(out) if out is not None else None
    if out_dir is not None:
        write_json(out_dir / CONFIG_NAME, config.to_dict())
        (out_dir / "checkpoints").mkdir(exist_ok=True)
    env = make_vec_env(config)
    model = make_model(config, env)
    log: list[dict[str, Any]] = []
    t0 = [0.0]
    model.learn(config.timesteps, callback=_callback(config, out_dir, progress, log, t0))
    speed = config.timesteps / max(t0[0], 1e-9)
    if out_dir is not None:
        model.save(out_dir / MODEL_NAME)
        write_csv(out_dir / "progress.csv", log)
        learning_curve(log, out_dir / "learning_curve.png", title=_title(config))
    env.close()
    return TrainResult(model, log, speed, out_dir)


def _title(config: TrainConfig) -> str:
    maps = (
        f"random maps {config.train_seeds[0]}:{config.train_seeds[1]}"
        if config.train_seeds
        else config.scenario
    )
    return f"{config.algo} on {maps}, {config.n_uavs} UAV(s), {config.observation} obs"


def learning_curve(log: list[dict[str, Any]], path: str | os.PathLike, title: str = "") -> None:
    """Agent P(>= k) with its 95 % interval and the reference's against training steps (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavthreat_env.atomic import atomic_write

    steps = [r["timesteps"] for r in log]
    fig, ax = plt.subplots(figsize=(6, 4))
    k = log[0]["k"] if log else 1
    ax.plot(steps, [r["agent_p_at_least_k"] for r in log], "o-", label="agent")
    ax.fill_between(
        steps,
        [r["agent_ci_low"] for r in log],
        [r["agent_ci_high"] for r in log],
        alpha=0.25,
        label="agent 95% interval",
    )
    if log:
        ax.axhline(log[-1]["reference_p_at_least_k"], color="k", ls="--", label="reference")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"P(at least {k} arrive)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)


def load_agent(model_path: str | os.PathLike) -> tuple[Any, TrainConfig]:
    """Load ``DIR/model.zip`` and the ``DIR/config.json`` written next to it by :func:`train`."""
    path = FilePath(model_path)
    if path.is_dir():
        path = path / MODEL_NAME
    if not path.is_file():
        raise ValueError(
            f"--model {os.fspath(model_path)!r} is not a file: give DIR/model.zip of a training run."
        )
    cfg_path = path.parent / CONFIG_NAME
    if not cfg_path.is_file():
        raise ValueError(
            f"{os.fspath(cfg_path)!r} is missing: the model needs the config.json that "
            "'uavthreat train' writes next to it."
        )
    try:
        data = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{os.fspath(cfg_path)!r} is not valid JSON: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != "uavthreat-train-config":
        raise ValueError(f"{os.fspath(cfg_path)!r} is not a uavthreat training config.")
    config = TrainConfig.from_dict(data)
    import torch

    torch.set_num_threads(1)
    try:
        model = _algo_class(config.algo).load(path, device="cpu")
    except Exception as exc:  # a corrupt or foreign zip
        raise ValueError(f"cannot load the model {os.fspath(path)!r}: {exc}") from None
    return model, config


# ================================================================================== CLI
def seed_range(text: str) -> tuple[int, int]:
    """argparse type: ``LO:HI`` (0 <= LO < HI), a half-open range of map seeds."""
    lo, sep, hi = text.partition(":")
    try:
        pair = (int(lo), int(hi))
    except ValueError:
        pair = None
    if not sep or pair is None or not 0 <= pair[0] < pair[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not LO:HI with 0 <= LO < HI (e.g. 0:10000)")
    return pair


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a stable-baselines3 agent (PPO, MaskablePPO, DQN) on a scenario",
        description=(
            "Train one shared policy for every UAV on the batched simulator; evaluate it against "
            "the Bellman-Ford reference every --eval-every steps; write config.json, model.zip, "
            "checkpoints/, progress.csv and learning_curve.png to --out."
        ),
    )
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--scenario", default="paper", help="registered scenario name (default: paper)")
    add_set_argument(p, "scenario parameter, repeatable (e.g. --set rows=20)")
    p.add_argument("--n-uavs", type=positive_int, default=1)
    p.add_argument("--timesteps", type=positive_int, default=300_000)
    p.add_argument("--seed", type=int, default=0, help="training seed (model and environment)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--observation", choices=("local", "grid"), default="local")
    p.add_argument("--local-size", type=positive_int, default=7)
    p.add_argument(
        "--reward",
        choices=REWARD_MODES,
        default=None,
        help="default: individual, at_least_k for teams",
    )
    p.add_argument("--k", type=positive_int, default=1, help="arrivals needed by at_least_k")
    p.add_argument("--step-cost", type=float, default=0.0)
    p.add_argument(
        "--progress-reward",
        type=float,
        default=0.5,
        help="weight of the potential-based shaping term (0: none)",
    )
    p.add_argument(
        "--progress",
        choices=("hops", "risk"),
        default="hops",
        help="potential of the shaping term: planner cost-to-go (risk) or moves (hops)",
    )
    p.add_argument(
        "--exposure-cost",
        type=float,
        default=1.0,
        help="weight of the dense Eq. 6 risk cost -log(1 - P(S)) per entered cell (0: none)",
    )
    p.add_argument("--max-cycles", type=positive_int, default=None)
    p.add_argument(
        "--n-episodes",
        type=positive_int,
        default=16,
        help="episodes stepped together (sub-envs = episodes x UAVs)",
    )
    p.add_argument(
        "--train-seeds",
        type=seed_range,
        default=None,
        metavar="LO:HI",
        help="a fresh map per episode from these seeds (random-areas)",
    )
    p.add_argument(
        "--eval-seeds",
        type=seed_range,
        default=None,
        metavar="LO:HI",
        help="held-out evaluation maps (disjoint from --train-seeds)",
    )
    p.add_argument("--eval-every", type=positive_int, default=50_000)
    p.add_argument("--eval-episodes", type=positive_int, default=100)
    p.add_argument("--checkpoint-every", type=positive_int, default=None)
    p.add_argument(
        "--stochastic-eval",
        action="store_true",
        help="evaluate by sampling the policy's actions (default: most probable action)",
    )
    p.add_argument(
        "--hp",
        dest="hyperparameters",
        action="append",
        type=parse_set,
        default=[],
        metavar="KEY=VALUE",
        help="hyperparameter override, repeatable (e.g. --hp gamma=0.99)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--engine",
        choices=("sb3", "rllib"),
        default="sb3",
        help="sb3: stable-baselines3 here (default); rllib: Ray RLlib PPO (baselines.rllib_train)",
    )
    from . import rllib_train  # imports no Ray: it is needed only by rllib_train.run

    rllib_train.add_arguments(p)


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    reward = args.reward or ("at_least_k" if args.n_uavs > 1 else "individual")
    return TrainConfig(
        algo=args.algo,
        scenario=args.scenario,
        scenario_kwargs=dict(args.scenario_params),
        n_uavs=args.n_uavs,
        observation=args.observation,
        local_size=args.local_size,
        reward=reward,
        k=args.k,
        step_cost=args.step_cost,
        progress_reward=args.progress_reward,
        progress=args.progress,
        exposure_cost=args.exposure_cost,
        max_cycles=args.max_cycles,
        timesteps=args.timesteps,
        seed=args.seed,
        n_episodes=args.n_episodes,
        train_seeds=args.train_seeds,
        eval_seeds=args.eval_seeds,
        eval_every=min(args.eval_every, args.timesteps),
        eval_episodes=args.eval_episodes,
        checkpoint_every=args.checkpoint_every,
        eval_deterministic=not args.stochastic_eval,
        hyperparameters=dict(args.hyperparameters),
    )


def run(args: argparse.Namespace) -> int:
    if getattr(args, "engine", "sb3") == "rllib":
        from .rllib_train import run as run_rllib

        return run_rllib(args)
    from uavthreat_env.sim import resolve_scenario

    config = config_from_args(args)
    params = dict(config.scenario_kwargs)
    if config.train_seeds is not None:
        params["seed"] = config.train_seeds[0]
    resolve_scenario(config.scenario, **params)  # a bad name or parameter fails before training
    result = train(config, args.out, progress=not args.no_progress)
    last = result.log[-1]
    print(
        f"trained {config.algo} for {config.timesteps} steps ({result.steps_per_second:.0f} steps/s): "
        f"P(>= {last['k']}) agent {last['agent_p_at_least_k']:.3f} "
        f"[{last['agent_ci_low']:.3f}, {last['agent_ci_high']:.3f}], "
        f"reference {last['reference_p_at_least_k']:.3f}; model in "
        f"{os.fspath(FilePath(args.out) / MODEL_NAME)}"
    )
    return 0
