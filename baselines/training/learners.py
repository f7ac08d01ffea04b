"""Policy networks by name and the imitation learners of ``uavthreat train``.

:data:`POLICIES` names the networks of ``--policy``: ``mlp`` (SB3's MLP ``[64, 64]``, any
observation), ``cnn`` (:func:`grid_cnn_class`),
``planner-vin`` (:class:`baselines.networks.planner_vin.PlannerPolicy` over the learned Bellman-Ford of
:class:`~baselines.networks.planner_vin.PlannerVIN`; under turn-limited kinematics over
:class:`~baselines.networks.heading_vin.HeadingPlannerVIN`, the same learned cost on the
(cell, heading) state graph, ``grid`` observation only), ``vin`` (a Value Iteration Network,
:class:`~baselines.networks.planner_vin.StandardVIN`) and ``team-planner-vin`` (the same policy over
:class:`baselines.networks.team_vin.TeamPlannerVIN`: the §7 sequential penalties of the UAVs before
this one, read from the identity channel; the default of teams); they read an image, ``grid`` or
``egocentric`` (``team-planner-vin``: ``grid`` only). :func:`policy_spec` gives the SB3
policy class and ``policy_kwargs`` of a name; the classes are importable, so ``PPO.load``
rebuilds them from ``model.zip``.

:func:`imitate` runs ``--algo bc`` (behaviour cloning on the planner's flights, Ross et al.
2011 round 0) or ``--algo dagger`` (DAgger, :func:`baselines.imitation.dagger`) on the policy
of an SB3 PPO model, labelled by :class:`baselines.imitation.expert.PlannerExpert` (under
turn-limited kinematics by :class:`baselines.imitation.heading_expert.HeadingPlannerExpert`, the
heading-aware planner's relative actions; every UAV its own route); ``bc+ppo`` is
behaviour cloning then PPO (:func:`baselines.training.trainer.train`). Every UAV-step flown counts
against the run's ``timesteps`` budget.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.training.train_config import GRID_POLICIES, POLICIES, TrainConfig
from uavthreat_env.sim import BatchSim, resolve_scenario

__all__ = [
    "POLICIES",
    "GRID_POLICIES",
    "IMITATION_ALGOS",
    "grid_cnn_class",
    "policy_spec",
    "make_imitation_sim",
    "mission_scenario",
    "imitate",
]

IMITATION_ALGOS = ("bc", "dagger", "bc+ppo")


def policy_spec(config: TrainConfig) -> tuple[Any, dict[str, Any]]:
    """``(policy class or name, policy_kwargs)`` of ``config.policy`` for the SB3 constructor."""
    hp = config.hp
    name = config.policy
    head = str(hp.get("planner_head", "q"))  # the imitation recipes' --hp planner_head
    if name == "planner-vin" and config.sim.kinematics == "turn-limited":
        from baselines.networks.heading_vin import heading_policy_kwargs
        from baselines.networks.planner_vin import PlannerPolicy

        return PlannerPolicy, heading_policy_kwargs(head=head)
    if name == "planner-vin":
        from baselines.networks.planner_vin import PlannerPolicy, planner_policy_kwargs

        return PlannerPolicy, planner_policy_kwargs(observation=config.sim.observation, head=head)
    if name == "team-planner-vin":
        from baselines.networks.planner_vin import PlannerPolicy
        from baselines.networks.team_vin import team_policy_kwargs

        sc = mission_scenario(config)
        pen = max(float(hp.get("expert_penalty", 1.0)), 1e-3)  # start at the expert's penalty
        # the team recipe was measured with the linear head: it keeps it unless asked
        team_head = str(config.hyperparameters.get("planner_head", "linear"))
        return PlannerPolicy, team_policy_kwargs(sc.origin, config.sim.n_uavs, pen, head=team_head)
    if name == "vin":
        from baselines.networks.planner_vin import vin_policy_kwargs

        return "MlpPolicy", vin_policy_kwargs(observation=config.sim.observation)
    kwargs: dict[str, Any] = {"net_arch": hp.get("net_arch", [64, 64])}
    if name == "cnn":
        kwargs.update(
            features_extractor_class=grid_cnn_class(),
            features_extractor_kwargs={"features_dim": hp.get("features_dim", 128)},
            normalize_images=False,
        )
    return "MlpPolicy", kwargs


def grid_cnn_class():
    """The :class:`GridCNN` features extractor class (built lazily: it needs torch)."""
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


def mission_scenario(config: TrainConfig):
    """The scenario of ``config`` (the first training map for random maps): its origin and
    target are those of every map of the run."""
    params = dict(config.scenario_kwargs)
    if config.train_seeds is not None:
        params["seed"] = config.train_seeds[0]
    return resolve_scenario(config.scenario, **params)


def make_imitation_sim(config: TrainConfig, i: int, n_envs: int) -> BatchSim:
    """The ``i``-th map of an imitation run: a training-range map drawn from ``(seed, i)``
    (random maps) or the fixed map; ``n_envs`` episodes of ``config``'s mission."""
    params = dict(config.scenario_kwargs)
    if config.train_seeds is not None:
        lo, hi = config.train_seeds
        params["seed"] = int(np.random.default_rng([config.seed, i]).integers(lo, hi))
    sc = resolve_scenario(config.scenario, **params)
    return BatchSim(sc, n_envs, config=config.eval_sim(), seed=config.seed * 1_000_003 + i)


def imitate(
    model: Any, config: TrainConfig, budget: int, algo: str | None = None
) -> dict[str, Any]:
    """Train ``model.policy`` in place by BC or DAgger of the planner within ``budget`` UAV-steps.

    Returns ``{"transitions": used, "history": [row per round]}``.
    """
    from baselines.imitation.dagger import dagger
    from baselines.imitation.expert import PlannerExpert
    from baselines.imitation.heading_expert import HeadingPlannerExpert

    algo = algo or config.algo
    hp = config.hp
    rounds = 1 if algo in ("bc", "bc+ppo") else int(hp["rounds"])
    per_round = int(hp["maps_per_round"]) * (int(hp["rounds"]) if rounds == 1 else 1)
    first, later = int(hp["episodes_first"]), int(hp["episodes_later"])

    def make_sim(i: int) -> BatchSim:
        return make_imitation_sim(config, i, first if i < per_round else later)

    # planner-vin reads the belief, own-cell and target channels only, not the identity: it
    # cannot tell teammates apart, so its labels are every UAV's own minimum-risk move ("same");
    # the other networks see the identity and learn the §7 team expert's labels.
    strategy = "same" if config.policy == "planner-vin" else "sequential-penalty"
    if config.sim.kinematics == "turn-limited":  # relative actions: the heading-aware planner
        expert: PlannerExpert = HeadingPlannerExpert(c=float(hp["expert_c"]))
    else:
        expert = PlannerExpert(
            c=float(hp["expert_c"]), penalty=float(hp["expert_penalty"]), strategy=strategy
        )
    res = dagger(
        model.policy,
        make_sim,
        expert,
        rounds=rounds,
        kind=config.sim.observation,
        local_size=config.sim.local_size,
        sims_per_round=per_round,
        expert_noise=float(hp["expert_noise"]),
        epochs=int(hp["bc_epochs"]),
        batch_size=int(hp["bc_batch_size"]),
        learning_rate=float(hp["bc_learning_rate"]),
        budget=int(budget),
        seed=config.seed,
    )
    return {"transitions": res.transitions, "history": res.history}
