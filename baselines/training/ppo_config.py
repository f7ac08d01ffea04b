"""The settings of a batched PPO / IPPO / MAPPO run: :class:`PPOConfig` and the recipe's defaults.

A :class:`PPOConfig` carries the simulation options as one validated
:class:`~uavthreat_env.config.SimConfig` (``config.sim``), like
:class:`~baselines.training.train_config.TrainConfig`; the other fields are the trainer's
hyperparameters, with their units below. ``config.json`` of a run is :meth:`PPOConfig.to_dict`
(format ``uavthreat-ppo-config``), read back by :meth:`PPOConfig.from_dict`, which validates every
field (a bad value is a ``ValueError`` naming the field).

Hyperparameters (defaults: the recipe of ``docs/benchmarks.md``, "Batched PPO")
-----------------------------------------------------------------------------
``n_episodes``    B, episodes stepped together [episodes]; one rollout is B m ``n_steps``
                  agent slots, of which the flying ones are trained on
``n_steps``       T, steps per episode slot and rollout [steps]
``n_epochs``      passes over a rollout per update
``batch_size``    minibatch [agent-steps]
``learning_rate`` Adam step size (eps 1e-5, as SB3)
``gamma``         discount per step; ``gae_lambda`` the GAE lambda
``clip_range``    PPO ratio clip epsilon
``ent_coef``      weight of the entropy bonus [loss per nat]; ``vf_coef`` weight of the value
                  loss (mean squared error); ``max_grad_norm`` global gradient-norm clip
``normalize_advantage`` advantages normalised per minibatch (as SB3)
``mask_actions``  illegal moves (the observation's ``action_mask``) get logit -inf: never sampled
``policy``        ``"mlp"`` (``local`` observation), ``"cnn"`` (``grid`` / ``egocentric``) or
                  ``"planner-vin"`` (``grid`` of a square grid: the planner-structured network,
                  :mod:`~baselines.training.ppo_networks`); ``"auto"`` picks ``mlp`` or ``cnn``
                  by observation; ``net_arch`` MLP widths; ``features_dim`` width of the
                  CNN's dense layer; ``temperature`` the ``planner-vin`` actor's starting
                  softmax temperature over ``-Q`` [cost units], learned after (high: the
                  first rollouts explore, as the MLP's near-uniform start does)
``critic``        ``"local"``: V of the UAV's own observation (PPO, IPPO); ``"state"``: V of the
                  episode's global state and the UAV's index, MAPPO's critic, which ``ppo`` /
                  ``ippo`` may take too (an asymmetric actor-critic: the actor still flies on its
                  own observation, the critic is used in training only); ``"auto"``: ``"state"``
                  for ``mappo``, else ``"local"``
``loss_impl``     ``"native"`` (this module's clipped loss and GAE in plain torch) or
                  ``"torchrl"`` (TorchRL's ``ClipPPOLoss`` and ``vec_generalized_advantage_estimate``)
``episodes_per_map``, ``map_steps`` random maps: episodes sharing a map, steps a map is kept
                  (default ``min(max_cycles, 64)``; :mod:`baselines.training.rollouts`)
``torch_threads`` torch intra-op threads (None: 1; two threads on two cores that other processes share ran 30x slower, measured)

The CNN (``observation="grid"``) costs about 8x the MLP per sample (``benchmarks/
bench_training.py``): :data:`CNN_PRESET` (2 epochs) is what reaches 10k agent-steps/s on 30 x 30.

``algo``: ``"ppo"`` and ``"ippo"`` are one algorithm (a shared actor, a critic on the UAV's own
observation: IPPO with parameter sharing, PPO for one UAV); ``"mappo"`` keeps the actor and gives
the critic the global ``state`` and the UAV's index (``critic="state"``, which the other two may
take as well).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from baselines.training.hyperparameters import HP_RANGES, check_setting
from baselines.training.sim_options import IMAGE_OBSERVATIONS, RunConfig
from uavthreat_env.config import SimConfig
from uavthreat_env.validation import check_bool, check_choice, check_int

__all__ = [
    "PPO_ALGOS",
    "PPO_POLICIES",
    "VIN_TEMPERATURE",
    "PPO_SIM",
    "CNN_PRESET",
    "PPOConfig",
    "FORMAT",
    "WEIGHTS_NAME",
    "CONFIG_NAME",
]

PPO_ALGOS = ("ppo", "ippo", "mappo")
#: The networks of :mod:`baselines.training.ppo_networks` (``policy``; ``"auto"`` besides).
PPO_POLICIES = ("mlp", "cnn", "planner-vin")
#: The starting temperature of the ``planner-vin`` actor's softmax over ``-Q`` (``temperature``,
#: module doc): 1 makes the first rollouts explore; the SB3 engine's 0.05 left seeds on the
#: route of their random first cost (docs/leaderboard.md, the ``ppo-vin`` sweep).
VIN_TEMPERATURE = 1.0
FORMAT = "uavthreat-ppo-config"
VERSION = 1
CONFIG_NAME = "config.json"
#: The weights of a run: a plain ``state_dict`` of tensors (``torch.load(weights_only=True)``).
WEIGHTS_NAME = "model.pt"

#: The recipe's reward (docs/benchmarks.md, "Batched PPO"): arrival +1; a step cost of 0.01 so
#: that loitering is never free; the potential-based progress term (weight 1) on the planner's
#: cost-to-go (``"risk"``: it points along the zero-risk detour of ``tiny``, where the hop distance
#: points into the threats); and the Eq. 6 exposure cost at weight 0.2. Measured on ``tiny``
#: (1M agent-steps): exposure 0 let 3 of 5 seeds settle on the risky direct route (success
#: 0.068: a loss where the potential is negative is no loss to the shaped return), exposure 0.3
#: and 1.0 kept success at 0 (moving near the threats cost more than the agent found by
#: exploring), 0.1 and 0.2 learned the detour on every seed tried.
PPO_SIM = SimConfig(
    n_uavs=1,
    observation="local",
    reward_weights={"arrival": 1.0, "step_cost": 0.01, "progress": 1.0, "exposure": 0.2},
    progress_potential="risk",
)

#: Hyperparameters of the map-wide CNN for speed (``--hp n_epochs=2``; module doc).
CNN_PRESET: dict[str, Any] = {"n_epochs": 2}


@dataclass(frozen=True, init=False)
class PPOConfig(RunConfig):
    """Everything a batched PPO run needs (module doc); saved as ``config.json``.

    The fields of :class:`~baselines.training.sim_options.RunConfig` (``sim`` default
    :data:`PPO_SIM`; SimConfig fields given as keywords override it: ``PPOConfig(n_uavs=3,
    reward="at_least_k")``), and the trainer's hyperparameters.
    """

    # The defaults of the recipe (RunConfig leaves these to each kind of run).
    scenario: str = "tiny"
    sim: SimConfig = PPO_SIM
    timesteps: int = 1_000_000
    n_episodes: int = 1024
    eval_every: int = 250_000
    eval_episodes: int = 200
    # Hyperparameters, one typed field each: alike in shape to one another, to RLlibTrainConfig's
    # (another library's names) and to RolloutStats' counters by nature, not one thing twice.
    n_steps: int = 16
    n_epochs: int = 4
    batch_size: int = 4096
    learning_rate: float = 1e-3
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    normalize_advantage: bool = True
    mask_actions: bool = True
    net_arch: tuple[int, ...] = (64, 64)
    features_dim: int = 128
    temperature: float = VIN_TEMPERATURE
    critic: str = "auto"
    loss_impl: str = "native"
    episodes_per_map: int = 16
    map_steps: int | None = None
    torch_threads: int | None = None

    def __post_init__(self) -> None:
        self._check_run(PPO_ALGOS, PPO_POLICIES, "drop it")
        put = object.__setattr__
        # the hyperparameter fields (those of the shared table of ranges; RunConfig checks its own)
        for name in (f.name for f in dataclasses.fields(self) if f.name in HP_RANGES):
            accepted = HP_RANGES[name]
            value = check_setting(name, getattr(self, name), accepted, key=name)
            put(self, name, value if accepted.integer else float(value))
        for name in ("normalize_advantage", "mask_actions"):
            put(self, name, check_bool(name, getattr(self, name)))
        check_choice("loss_impl", self.loss_impl, ("native", "torchrl"))
        check_choice("critic", self.critic, ("auto", "local", "state"))
        if self.critic == "auto":
            put(self, "critic", "state" if self.algo == "mappo" else "local")
        if self.algo == "mappo" and self.critic == "local":
            raise ValueError(
                "critic='local' with algo='mappo': MAPPO's critic reads the global state; a "
                "critic on the UAV's own observation is algo='ippo'."
            )
        reads = {"mlp": ("local",), "cnn": IMAGE_OBSERVATIONS, "planner-vin": ("grid",)}[
            self.policy
        ]
        if self.sim.observation not in reads:
            raise ValueError(
                f"policy={self.policy!r} does not read observation={self.sim.observation!r}: "
                "use policy='mlp' with 'local', 'cnn' with 'grid' or 'egocentric', and "
                "'planner-vin' with 'grid'."
            )
        arch = self.net_arch
        if not isinstance(arch, (list, tuple)) or not all(
            isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in arch
        ):
            raise ValueError(f"net_arch={arch!r}: give a list of layer widths, ints >= 1.")
        put(self, "net_arch", tuple(arch))
        if self.map_steps is not None:
            put(self, "map_steps", check_int("map_steps", self.map_steps, 1))
        if self.torch_threads is not None:
            put(self, "torch_threads", check_int("torch_threads", self.torch_threads, 1))

    # ------------------------------------------------------------------ derived
    @property
    def centralised(self) -> bool:
        """The critic reads the global state (MAPPO, or ``critic="state"``)."""
        return self.critic == "state"

    @property
    def rollout_slots(self) -> int:
        """Agent slots of one rollout, B m T (the flying ones are trained on)."""
        return self.n_episodes * int(self.sim.n_uavs or 1) * self.n_steps

    def hyperparameters(self) -> dict[str, Any]:
        """The fields other than the mission and the evaluation (for logs)."""
        skip = {"algo", "scenario", "scenario_kwargs", "sim", "train_seeds", "eval_seeds"}
        return {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in skip
        }

    def _learner_gamma(self) -> tuple[Any, str]:
        return self.gamma, "gamma"

    # ------------------------------------------------------------------ JSON
    _FORMAT = FORMAT
    _VERSION = VERSION

    @classmethod
    def from_dict(cls, data: object) -> PPOConfig:
        """The config of :meth:`to_dict`; anything else raises ``ValueError`` naming it."""
        if not isinstance(data, dict):
            raise ValueError(f"config is a {type(data).__name__}, not a JSON object.")
        if data.get("format") != FORMAT:
            raise ValueError(f"config has format {data.get('format')!r}: expected {FORMAT!r}.")
        if data.get("version") != VERSION:
            raise ValueError(f"config has version {data.get('version')!r}: expected {VERSION}.")
        data = {k: v for k, v in data.items() if k not in ("format", "version")}
        if not isinstance(data.get("sim"), dict):
            raise ValueError("config has no 'sim' object: give the config.json a run wrote.")
        return cls._from_fields(data)
