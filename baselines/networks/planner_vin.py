"""Policies with a map-wide receptive field for the ``grid`` and ``egocentric`` observations
(SB3 feature extractors).

The ``grid`` observation of one UAV is a ``(C, rows, cols)`` float32 image whose channels are
``uavthreat_env.observations.GRID_CHANNELS``: 0 the belief P(S) (Eq. 2), 1 the UAV's own cell,
2 its active teammates, 3 the target. A small CNN sees a few cells around each pixel; the
planner's decision depends on the whole map. Two networks that can compute it:

:class:`PlannerVIN`  the planner's own structure. A learned per-cell cost ``w_j`` from P(S_j)
                     (1x1 convolutions on ``[P(S), -log(1 - P(S))]``, Eq. 6/7 being one such
                     cost), then K rounds of Bellman-Ford (Eq. 8) on the image,
                     ``V_i <- min_{j in N(i)} (w_j + V_j)``, ``V_target = 0``, as a 3x3 min-pool
                     (8-neighbour square grid; cross-shaped for 4-neighbour), and a read-out at
                     the UAV's cell: ``Q_k = w_j + V_j`` of the neighbour j in direction k. With
                     hand-set weights it *is* Bellman-Ford (``tests/baselines/networks/test_planner_vin.py``).
:class:`StandardVIN` a Value Iteration Network (Tamar et al. 2016): a reward map from a 3x3
                     convolution, K rounds of ``Q = conv3x3([r, V])``, ``V = max_a Q``, and the
                     Q channels at the UAV's cell as features.

Both read the map (belief and target channels) and the UAV's own cell; the teammates channel
is ignored (the planner flies one UAV). Value iteration runs once per distinct map of a batch,
so a batch of many states of a few maps costs a few value iterations.

Both also take the ``egocentric`` observation (``observation="egocentric"``: the map re-centred
on the UAV, :mod:`uavthreat_env.observations`): its first four channels are the grid's, its
padding reads P(S) = 1, which the learned cost makes impassable, so value iteration on the
padded image computes the same cost-to-go on the map cells (translation equivariance; checked
against Bellman-Ford in ``tests/baselines/networks/test_planner_vin.py``). The default K is then taken from
the map's size, not the padded image's. Value iteration there runs once per *state* (every
move shifts the image), so a batch costs more than on the ``grid`` observation.

Both are :class:`BaseFeaturesExtractor` s; :class:`PlannerPolicy` is an ``ActorCriticPolicy``
whose action logits start as ``-Q / temperature`` (the Q read-out in the grid's direction
order), so a PPO model built with ``PPO(PlannerPolicy, env, policy_kwargs=...)`` (see
:func:`planner_policy_kwargs`) can load the weights of a cloned policy and fine-tune them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from baselines.networks.value_kernels import MinPlusValue, frame_index, value_fixed_point
from uavthreat_env.validation import check_choice, check_int, check_real

__all__ = [
    "BIG",
    "MAP_OBSERVATIONS",
    "SQUARE8_OFFSETS",
    "SQUARE4_OFFSETS",
    "direction_offsets",
    "PlannerVIN",
    "StandardVIN",
    "PlannerPolicy",
    "QHead",
    "PLANNER_HEADS",
    "planner_policy_kwargs",
    "vin_policy_kwargs",
    "count_parameters",
    "distinct_maps",
]

BIG = 1e4  # stands for an infinite cost-to-go: finite, so gradients never meet inf - inf
# (d_row, d_col) of the directions of SquareGrid (uavthreat_env.grid), in its order
SQUARE8_OFFSETS = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
SQUARE4_OFFSETS = ((0, 1), (1, 0), (0, -1), (-1, 0))
BELIEF, OWN, TEAMMATES, TARGET = 0, 1, 2, 3  # channels of the grid (and egocentric) observation
#: The observations the networks here read: both images with the grid's first four channels.
MAP_OBSERVATIONS = ("grid", "egocentric")


def direction_offsets(connectivity: int) -> tuple[tuple[int, int], ...]:
    """The (d_row, d_col) of each action of a square grid of ``connectivity`` 4 or 8."""
    check_choice("connectivity", connectivity, (4, 8))
    return SQUARE8_OFFSETS if connectivity == 8 else SQUARE4_OFFSETS


def _check_box(
    observation_space: spaces.Space, observation: str = "grid"
) -> tuple[int, int, int, int]:
    """``(C, H, W, default K)`` of an image observation space; K = 2 (rows + cols) of the map
    (the egocentric image of an r x c map is (2r - 1) x (2c - 1), hex 2c columns)."""
    check_choice("observation", observation, MAP_OBSERVATIONS)
    shape = getattr(observation_space, "shape", None)
    if not isinstance(observation_space, spaces.Box) or shape is None or len(shape) != 3:
        raise ValueError(
            f"observation_space={observation_space!r} is not a (C, rows, cols) Box: use the "
            "'grid' or 'egocentric' observation (observation='grid')."
        )
    if shape[0] < 4:
        raise ValueError(
            f"observation_space has {shape[0]} channels: the grid observation has at least 4 "
            "(belief P(S), own cell, teammates, target)."
        )
    c, h, w = (int(x) for x in shape)
    rows, cols = (h, w) if observation == "grid" else ((h + 1) // 2, (w + 1) // 2)
    return c, h, w, 2 * (rows + cols)


def _neighbour_stack(x: torch.Tensor, offsets, fill: float) -> torch.Tensor:
    """(N, D, H, W): ``x`` (N, H, W) of the neighbour in each direction (``fill`` off the grid)."""
    H, W = x.shape[-2:]
    p = F.pad(x, (1, 1, 1, 1), value=fill)
    return torch.stack([p[:, 1 + dr : 1 + dr + H, 1 + dc : 1 + dc + W] for dr, dc in offsets], 1)


def _min_over_neighbours(x: torch.Tensor, connectivity: int, soft_tau: float) -> torch.Tensor:
    """min over the neighbours j of x_j, (N, H, W); the cell itself is included on square-8
    (harmless: with costs > 0 the cell's own ``w_i + V_i`` never beats its neighbours)."""
    if soft_tau > 0.0:
        nb = _neighbour_stack(x, direction_offsets(connectivity), BIG)
        return -soft_tau * torch.logsumexp(-nb / soft_tau, dim=1)
    if connectivity == 8:  # one C++ kernel: min-pool = -maxpool(-x), padding reads +inf
        return -F.max_pool2d(-x.unsqueeze(1), 3, stride=1, padding=1).squeeze(1)
    return _neighbour_stack(x, SQUARE4_OFFSETS, BIG).amin(dim=1)


def _image_neighbours(h: int, w: int, offsets) -> torch.Tensor:
    """(h * w, D) flat index of each pixel's neighbour in each direction, h * w off the image."""
    r, c = np.divmod(np.arange(h * w), w)
    out = np.empty((h * w, len(offsets)), dtype=np.int64)
    for d, (dr, dc) in enumerate(offsets):
        rr, cc = r + dr, c + dc
        inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        out[:, d] = np.where(inside, rr * w + cc, h * w)
    return torch.from_numpy(out)


_MAP_CHANNELS = np.array([BELIEF, TARGET], dtype=np.int64)


def distinct_maps(obs: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``(maps (U, 2, H, W), inv (N,), cell (N,), hit (N,))`` of a batch of image observations:
    the distinct maps (belief and target channels: what the value depends on), each row's map,
    its own cell (the first non-zero pixel of the own-cell channel; 0 if none) and the value
    there (1, or 0 for a row without an own cell). Value iteration then runs once per map
    however many UAV states of it the batch holds; maps are compared exactly
    (:func:`baselines.networks.value_kernels.frame_index`)."""
    x = obs.detach().to("cpu", torch.float32).contiguous().numpy()
    rep, inv, cell, hit = (
        torch.from_numpy(a).to(obs.device) for a in frame_index(x, _MAP_CHANNELS, OWN)
    )
    return obs[rep][:, [BELIEF, TARGET]], inv, cell, hit


class PlannerVIN(BaseFeaturesExtractor):
    """Learned per-cell cost + K rounds of Bellman-Ford min + Q read-out at the UAV's cell.

    Features (``D + 1`` values): ``Q_k - min_k Q_k`` for the D directions (clipped to
    ``[0, q_clip]``; the shift leaves a softmax over ``-Q`` unchanged) and the UAV's own
    cost-to-go ``V`` (clipped), for the critic.

    Parameters
    ----------
    observation_space : Box (C, rows, cols)
    n_rounds : int, optional
        Bellman-Ford rounds K (default ``2 (rows + cols)``, at least the moves of any path the
        planner flies on these maps; the prototype used 60 on 30x30).
    hidden : int
        Width of the 1x1-convolution cost network.
    connectivity : {8, 4}
        Square-grid neighbourhood of the actions.
    min_cost : float
        Floor of the learned cost (the c of Eq. 7: keeps every move's cost > 0).
    soft_tau : float
        0 (default): hard min; > 0: soft-min ``-tau logsumexp(-x / tau)`` (smoother gradients).
    q_clip : float
        Clip of the features (values above are as good as impassable).
    observation : {"grid", "egocentric"}
        The observation kind of ``observation_space`` (module doc); sets the default K.
    """

    # StandardVIN's and the scenario factories' parameter lists are alike in shape only.
    def __init__(
        self,
        observation_space: spaces.Box,
        n_rounds: int | None = None,
        hidden: int = 32,
        connectivity: int = 8,
        min_cost: float = 0.01,
        soft_tau: float = 0.0,
        q_clip: float = 30.0,
        observation: str = "grid",
    ) -> None:
        _, h, w, default_rounds = _check_box(observation_space, observation)
        self.connectivity = check_choice("connectivity", connectivity, (4, 8))
        self.offsets = direction_offsets(self.connectivity)
        super().__init__(observation_space, len(self.offsets) + 1)
        self.n_rounds = (
            default_rounds
            if n_rounds is None
            else check_int("n_rounds", n_rounds, 1, hint="give the Bellman-Ford rounds K")
        )
        hidden = check_int("hidden", hidden, 1, hint="give the cost network's width")
        self.min_cost = check_real("min_cost", min_cost, 0.0, hint="give the cost floor >= 0")
        self.soft_tau = check_real("soft_tau", soft_tau, 0.0, hint="give 0 (hard min) or > 0")
        self.q_clip = check_real("q_clip", q_clip, 0.0, hint="give the feature clip > 0")
        self.cost_net = nn.Sequential(nn.Conv2d(2, hidden, 1), nn.ReLU(), nn.Conv2d(hidden, 1, 1))
        with torch.no_grad():  # start near the Eq. 7 cost: w = -log(1 - P) + c
            self.cost_net[2].bias.fill_(0.05)
        self.register_buffer("nb", _image_neighbours(h, w, self.offsets), persistent=False)
        self.n_slots = 1  # §7 slots of value maps (TeamPlannerVIN: one per UAV)
        self.cache_size = 512  # maps whose values calls without gradients keep
        self._cache: dict[tuple, tuple[torch.Tensor, torch.Tensor]] = {}

    @property
    def n_moves(self) -> int:
        """Actions the Q read-out gives (the grid's directions, in its order)."""
        return len(self.offsets)

    @property
    def grid_kind(self) -> str:
        """The grid kind the value iteration plans on: ``"square8"`` or ``"square4"``."""
        return "square8" if self.connectivity == 8 else "square4"

    # ------------------------------------------------------------------ pieces
    def cost(self, obs: torch.Tensor) -> torch.Tensor:
        """(N, H, W) learned cost of entering each cell (BIG where P(S) = 1: impassable);
        ``obs`` has the belief P(S) in channel 0."""
        p = obs[:, BELIEF].clamp(0.0, 1.0)
        f = torch.stack([p, -torch.log1p(-p.clamp(max=1.0 - 1e-6))], 1)
        # |.|: a cost >= min_cost whose gradient never dies (a ReLU here can stick at 0)
        w = self.cost_net(f).squeeze(1).abs() + self.min_cost
        return torch.where(p >= 1.0, torch.full_like(w, BIG), w)

    def value(self, cost: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """(N, H, W) cost-to-go after K rounds of ``V_i = min_j (w_j + V_j)``, V = 0 at the target.

        With the hard min on the CPU the rounds run compiled (:mod:`baselines.networks.value_kernels`:
        the same values bit for bit, and the gradient of the fixed point in one pass over the
        cells); a batch that has not reached its fixed point within K rounds, or the soft min,
        takes the unrolled torch loop, whose gradient runs through every round.
        """
        keep = 1.0 - target
        fast = self.soft_tau == 0.0 and cost.device.type == "cpu" and cost.dtype == torch.float32
        if fast:
            v_np, rounds = value_fixed_point(
                cost.detach().contiguous().numpy(),
                keep.detach().contiguous().numpy(),
                self.n_rounds,
                self.connectivity == 8,
                BIG,
            )
            v = torch.from_numpy(v_np)
            if not (torch.is_grad_enabled() and cost.requires_grad):
                return v
            if bool((rounds >= 0).all()):
                return MinPlusValue.apply(cost, keep.detach(), v, self.connectivity == 8, BIG)
        v = BIG * keep
        for _ in range(self.n_rounds):
            nv = torch.clamp(
                _min_over_neighbours(cost + v, self.connectivity, self.soft_tau), max=BIG
            )
            nv = nv * keep
            if torch.equal(nv, v):  # a fixed point: later rounds change neither V nor its gradient
                break
            v = nv
        return v

    # ------------------------------------------------------------------ read-out
    def uav_index(self, obs: torch.Tensor) -> torch.Tensor:
        """(N,) the §7 slot whose values each row reads (one UAV here: 0)."""
        return torch.zeros(len(obs), dtype=torch.long, device=obs.device)

    def slot_values(self, maps: torch.Tensor, n_idx: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(n_idx, U, n + 1) ``w + V`` flattened, with BIG in the off-image slot n, and
        (n_idx, U, n) ``V``, of slots 0..n_idx-1 on the distinct ``maps`` (U, 2, H, W) (belief,
        target). One slot here; :class:`baselines.networks.team_vin.TeamPlannerVIN` adds the §7
        penalties of the UAVs before each slot."""
        w = self.cost(maps[:, :1])
        v = self.value(w, maps[:, 1])
        return self._padded(w + v)[None], v.flatten(1)[None]

    @staticmethod
    def _padded(x: torch.Tensor) -> torch.Tensor:
        """(U, n + 1): ``x`` (U, H, W) flattened with BIG in the off-image slot."""
        return torch.cat([x.flatten(1), x.new_full((len(x), 1), BIG)], 1)

    def train(self, mode: bool = True):
        if mode:  # the weights are about to change (SB3 calls train(False) on every predict)
            self._cache.clear()
        return super().train(mode)

    def _cached_values(self, maps: torch.Tensor, n_idx: int) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`slot_values` of every slot, remembered per map for calls without gradients."""
        version = tuple(p._version for p in self.parameters())
        keys = [(version, m.numpy().tobytes()) for m in maps]
        missing = [j for j, k in enumerate(keys) if k not in self._cache]
        if missing and len(self._cache) + len(missing) > self.cache_size:
            self._cache.clear()  # the maps found in it are gone too: compute every one
            missing = list(range(len(keys)))
        if missing:
            wv, v = self.slot_values(maps[missing], self.n_slots)
            for r, j in enumerate(missing):
                self._cache[keys[j]] = (wv[:, r], v[:, r])
        got = [self._cache[k] for k in keys]
        wv = torch.stack([g[0] for g in got], 1)[:n_idx]
        v = torch.stack([g[1] for g in got], 1)[:n_idx]
        return wv, v

    def q_values(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(N, D) ``Q_k = w_j + V_j`` of the neighbour in each direction and (N,) own V
        (0 for a row without an own cell)."""
        maps, inv, cell, hit = distinct_maps(obs)
        idx = self.uav_index(obs)
        n_idx = int(idx.max()) + 1
        if torch.is_grad_enabled() or obs.device.type != "cpu":
            WV, V = self.slot_values(maps, n_idx)  # (n_idx, U, n + 1), (n_idx, U, n)
        else:  # rollouts and evaluations ask about the same few maps step after step
            WV, V = self._cached_values(maps, n_idx)
        hit = hit.to(WV.dtype)  # 1 at the UAV's cell (0: no own cell)
        q = WV[idx[:, None], inv[:, None], self.nb[cell]] * hit[:, None]
        return q, V[idx, inv, cell] * hit

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        q, v_own = self.q_values(obs)
        rel = (q - q.min(dim=1, keepdim=True).values).clamp(max=self.q_clip)
        return torch.cat([rel, v_own.clamp(max=self.q_clip).unsqueeze(1)], 1)


class StandardVIN(BaseFeaturesExtractor):
    """A Value Iteration Network (Tamar et al. 2016) on the grid observation.

    ``h = conv3x3([P(S), target])`` (``hidden`` channels, ReLU; the map, as in Tamar et al.,
    with the UAV's position used only by the attention read-out), reward ``r = conv1x1(h)``, then K rounds
    of ``Q = conv3x3([r, V])`` (``n_q`` channels), ``V = max_a Q``; the features are the
    ``n_q`` Q channels at the UAV's cell (attention on the own-cell channel). ``observation``
    (``"grid"`` or ``"egocentric"``) sets the default K, as for :class:`PlannerVIN`.
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        n_rounds: int | None = None,
        hidden: int = 16,
        n_q: int = 10,
        observation: str = "grid",
    ) -> None:
        c, rows, cols, default_rounds = _check_box(observation_space, observation)
        n_q = check_int("n_q", n_q, 1, hint="give the number of Q channels")
        super().__init__(observation_space, n_q)
        self.n_rounds = (
            default_rounds
            if n_rounds is None
            else check_int("n_rounds", n_rounds, 1, hint="give the value-iteration rounds K")
        )
        hidden = check_int("hidden", hidden, 1, hint="give the hidden channels")
        self.h = nn.Conv2d(2, hidden, 3, padding=1)  # the map: belief P(S) and target
        self.r = nn.Conv2d(hidden, 1, 1)
        self.q_r = nn.Conv2d(1, n_q, 3, padding=1, bias=False)
        self.q_v = nn.Conv2d(1, n_q, 3, padding=1, bias=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        maps, inv, _, _ = distinct_maps(obs)
        r = self.r(F.relu(self.h(maps)))
        qr = self.q_r(r)  # the reward part of Q is the same every round
        q = qr
        for _ in range(self.n_rounds):
            v = q.amax(dim=1, keepdim=True)
            q = qr + self.q_v(v)
        own = obs[:, OWN].flatten(1).unsqueeze(1)  # (N, 1, HW)
        return (q.flatten(2)[inv] * own).sum(-1)


class QHead(nn.Module):
    """Action logits ``-(Q_k - min Q) / T`` from the first ``n_actions`` features (the relative
    Q values of :class:`PlannerVIN`), with one learned temperature ``T > 0`` and nothing else:
    the planner's own decision rule, softened."""

    def __init__(self, n_actions: int, temperature: float) -> None:
        super().__init__()
        self.n_actions = int(n_actions)
        self.out_features = self.n_actions
        self.log_temperature = nn.Parameter(torch.tensor(float(temperature)).log())

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        return -latent[..., : self.n_actions] / self.log_temperature.exp()


#: The action heads of :class:`PlannerPolicy`.
PLANNER_HEADS = ("linear", "q")


class PlannerPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` over :class:`PlannerVIN` whose logits start as ``-Q / temperature``.

    Use it with ``net_arch=dict(pi=[], vf=[...])`` (:func:`planner_policy_kwargs`): the action
    head then reads the features directly. ``head="linear"`` (the constructor's default, that
    of models saved before the choice existed): SB3's linear layer over all ``D + 1`` features,
    initialised to ``-I / temperature`` on the Q features (0 on the value feature and the bias),
    so an untrained policy already flies towards the lowest ``Q`` of its current cost estimate;
    training may then give weight to the own cost-to-go ``V`` and a bias per direction.
    ``head="q"`` (:class:`QHead`, what :func:`planner_policy_kwargs` gives new runs): the logits
    are ``-(Q - min Q) / T`` with a learned temperature alone, so the decision depends on
    differences of Q only, which keep their scale on maps of any size, where ``V`` grows with
    the routes (docs/benchmarks.md, Generalisation). Masked PPO and plain PPO accept both.
    """

    def __init__(
        self, *args: Any, temperature: float = 0.05, head: str = "linear", **kwargs: Any
    ) -> None:
        self.temperature = check_real(
            "temperature", temperature, 1e-6, hint="give the softmax temperature on -Q (> 0)"
        )
        self.head = check_choice("head", head, PLANNER_HEADS)
        kwargs.setdefault("ortho_init", False)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        fx = self.features_extractor
        n = getattr(self.action_space, "n", None)
        if isinstance(fx, PlannerVIN) and n != fx.n_moves:
            # the Q read-out is in the square grid's direction order (or the 3 relative turns
            # of HeadingPlannerVIN): any other action set (hex: 6 moves; square-4 under
            # connectivity=8; turn-limited under PlannerVIN: 3) would be misread
            raise ValueError(
                f"PlannerPolicy reads {fx.n_moves} moves ({type(fx).__name__} on a square grid "
                f"of connectivity {fx.connectivity}) but the action space is "
                f"{self.action_space}: use a square grid with matching connectivity (free "
                "kinematics: PlannerVIN; turn-limited: HeadingPlannerVIN), or policy cnn / vin."
            )
        head = self.action_net
        n_act = head.out_features
        if self.head == "q":
            if head.in_features < n_act:
                raise ValueError(
                    f"head='q' reads {n_act} Q values but the features have "
                    f"{head.in_features}: use it over PlannerVIN (net_arch pi=[])."
                )
            self.action_net = QHead(n_act, self.temperature)
            # a new parameter: the optimizer is built again over the policy's parameters
            self.optimizer = self.optimizer_class(
                self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
            )
            return
        if head.in_features >= n_act:  # features start with the D Q values
            with torch.no_grad():
                head.weight.zero_()
                head.weight[:, :n_act] = -torch.eye(n_act) / self.temperature
                head.bias.zero_()
        # the optimizer was built over the parameters before re-initialising: same tensors


def planner_policy_kwargs(
    n_rounds: int | None = None,
    hidden: int = 32,
    connectivity: int = 8,
    temperature: float = 0.05,
    soft_tau: float = 0.0,
    vf: tuple[int, ...] = (64,),
    observation: str = "grid",
    head: str = "q",
) -> dict[str, Any]:
    """``policy_kwargs`` of :class:`PlannerPolicy` (``PPO(PlannerPolicy, env, policy_kwargs=...)``)
    on the ``observation`` kind (``"grid"`` or ``"egocentric"``), with the action ``head``
    (default ``"q"``: :class:`QHead`)."""
    check_choice("observation", observation, MAP_OBSERVATIONS)
    check_choice("head", head, PLANNER_HEADS)
    return dict(
        features_extractor_class=PlannerVIN,
        features_extractor_kwargs=dict(
            n_rounds=n_rounds,
            hidden=hidden,
            connectivity=connectivity,
            soft_tau=soft_tau,
            observation=observation,
        ),
        net_arch=dict(pi=[], vf=list(vf)),
        normalize_images=False,
        share_features_extractor=True,
        temperature=temperature,
        head=head,
    )


def vin_policy_kwargs(
    n_rounds: int | None = None,
    hidden: int = 16,
    n_q: int = 10,
    pi: tuple[int, ...] = (64,),
    observation: str = "grid",
) -> dict[str, Any]:
    """``policy_kwargs`` of an ``ActorCriticPolicy`` over :class:`StandardVIN` (one hidden
    layer of 64 on the read-out: a linear head reached 0.69-0.80 held-out agreement on
    ``tiny``, the hidden layer 0.97) on the ``observation`` kind."""
    check_choice("observation", observation, MAP_OBSERVATIONS)
    return dict(
        features_extractor_class=StandardVIN,
        features_extractor_kwargs=dict(
            n_rounds=n_rounds, hidden=hidden, n_q=n_q, observation=observation
        ),
        net_arch=dict(pi=list(pi), vf=[64]),
        normalize_images=False,
    )


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters (the networks here have a few thousand)."""
    return int(sum(np.prod(p.shape) for p in module.parameters() if p.requires_grad))
