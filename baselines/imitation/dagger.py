"""Behaviour cloning and DAgger of the planner on SB3 policy classes.

Written on stable-baselines3's ``ActorCriticPolicy`` / sb3-contrib's ``MaskableActorCriticPolicy``
directly (the ``imitation`` package pins an older Gymnasium and SB3), so a cloned policy's
``state_dict`` loads into ``PPO(policy=..., policy_kwargs=...)`` for fine-tuning
(:func:`load_into_ppo`).

:func:`behaviour_cloning`  cross-entropy on the expert's action, or on the *set* of optimal
                           moves (ties of :class:`baselines.imitation.expert.PlannerExpert`): maximise
                           ``log sum_{a in optimal} pi(a | s)``, which lets the policy pick any
                           of the equally good moves.
:func:`dagger`             Ross et al. 2011: round 0 flies the expert (with a little action
                           noise, for coverage), later rounds fly the current policy on fresh
                           :class:`BatchSim` s; every visited state is labelled by the expert,
                           aggregated, and the policy retrained. High agreement on the expert's
                           states hides low agreement on the states the policy itself visits;
                           DAgger trains on the latter.
:func:`rollout`            one batched rollout (the data collection and the evaluation of both).

2-cycles: policies that imitate a planner tend to fail by flipping between two cells next to a
threat (each cell's move points at the other). With ``guard_cycles`` a rollout replaces a move
back into the cell the UAV left on its previous step by the expert's move, counts it, and gives
that state ``cycle_weight`` in the dataset, so training concentrates on the states that cycle.

Observations are those of ``uavthreat_env.observations.observations(sim, episodes, uavs, kind,
local_size)``, stored in a :class:`baselines.imitation.dataset.Dataset` (each as its difference to a base
observation of its episode).

Measured (2-core machine shared with other jobs; ``random-areas`` 30x30, 1 UAV,
:class:`baselines.networks.planner_vin.PlannerPolicy`, K = 60: a 129-parameter cost network, 914 parameters
with the heads): DAgger with 4 rounds of 50 training maps (round 0: the expert with 20 % random
moves, 8 episodes per map; later rounds: the policy, 3 episodes per map), 2 epochs per round,
about 29k-30k transitions and 2.5-3.5 minutes of training, flew held-out maps ``100000-100199``
with a mean survival of 0.878 and 0.879 (two training seeds) against 0.884 for the c = 0
Bellman-Ford path: 0.994 of the reference, every map reached, no cycles. The same policy after
round 0 alone (plain behaviour cloning on the expert's states) reached 0.882 and 0.940 of the
reference, with 2 maps lost to a 2-cycle in one seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from baselines.imitation.dataset import Dataset
from baselines.imitation.expert import INACTIVE, PlannerExpert
from baselines.logits import policy_logits
from uavthreat_env.observations import observations
from uavthreat_env.sim import BatchSim
from uavthreat_env.validation import as_generator, check_int, check_probability, check_real

__all__ = [
    "Dataset",
    "RolloutStats",
    "BCResult",
    "DAggerResult",
    "policy_logits",
    "policy_actions",
    "rollout",
    "behaviour_cloning",
    "dagger",
    "load_into_ppo",
]


# ================================================================================ policies
def _masked(logits: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return logits
    ok = mask | ~mask.any(dim=1, keepdim=True)  # no legal move: leave the row as it is
    return logits.masked_fill(~ok, -1e9)


def policy_actions(
    policy: Any,
    obs: NDArray[np.float32],
    mask: NDArray[np.bool_] | None = None,
    deterministic: bool = True,
    rng: np.random.Generator | None = None,
    batch_size: int = 1024,
) -> NDArray[np.int64]:
    """(N,) actions of ``policy``: the most probable (or a sampled) legal action."""
    out = np.empty(len(obs), dtype=np.int64)
    rng = rng or np.random.default_rng(0)
    with torch.no_grad():
        for s in range(0, len(obs), batch_size):
            lg = policy_logits(policy, obs[s : s + batch_size])
            m = (
                None
                if mask is None
                else torch.as_tensor(np.asarray(mask[s : s + batch_size], bool))
            )
            lg = _masked(lg, m)
            if deterministic:
                out[s : s + len(lg)] = lg.argmax(dim=1).cpu().numpy()
            else:
                p = torch.softmax(lg.double(), dim=1).cpu().numpy()
                u = rng.random((len(p), 1)) * p.sum(1, keepdims=True)
                out[s : s + len(p)] = np.minimum((np.cumsum(p, 1) < u).sum(1), p.shape[1] - 1)
    return out


# ================================================================================ rollouts
@dataclass
class RolloutStats:
    """What a rollout measured: UAV-steps flown (env transitions), UAVs, arrivals, agreement of
    the flown policy with the expert on the visited states, 2-cycles the guard broke."""

    # counters, one int field each: alike in shape to the configs' field lists by nature
    transitions: int = 0
    uavs: int = 0
    arrived: int = 0
    agree: int = 0
    decisions: int = 0
    cycles: int = 0

    @property
    def success(self) -> float:
        return self.arrived / max(self.uavs, 1)

    @property
    def agreement(self) -> float:
        return self.agree / max(self.decisions, 1)


def rollout(
    sim: BatchSim | Sequence[BatchSim],
    act: Callable[[NDArray[np.float32], NDArray[np.bool_]], NDArray[np.int64]] | None,
    expert: PlannerExpert,
    *,
    kind: str = "grid",
    local_size: int = 7,
    dataset: Dataset | None = None,
    beta: float = 0.0,
    noise: float = 0.0,
    guard_cycles: bool = True,
    cycle_weight: float = 4.0,
    seed: int | np.random.Generator | None = 0,
) -> RolloutStats:
    """Reset ``sim``, fly every episode to its end; label the visited states and record them.

    ``sim`` is one :class:`BatchSim` or several, flown in lockstep: each step asks ``act`` once
    for the active UAVs of all of them (a map-wide network then runs one batched call per step,
    not one per map). Each step, every active UAV takes the expert's move with probability
    ``beta`` (1: the expert flies), else ``act(obs, mask)`` (``None``: the expert); then with
    probability ``noise`` a uniformly random legal move. With ``guard_cycles``, a move back into
    the cell the UAV left on its previous step (and not among the optimal moves) is replaced by
    the expert's move and the state gets ``cycle_weight``; a rollout's success then counts the
    guarded flights. States go to ``dataset`` (if given) with the expert's optimal-move sets.
    The random draws go sim by sim in the given order, so one sim flies as it does alone.
    """
    beta = check_probability("beta", beta)
    noise = check_probability("noise", noise)
    cycle_weight = check_real("cycle_weight", cycle_weight, 0.0, hint="give a weight >= 0")
    rng = as_generator(seed)
    sims = [sim] if isinstance(sim, BatchSim) else list(sim)
    if not sims or not all(isinstance(x, BatchSim) for x in sims):
        raise ValueError(f"sim={sim!r}: give a BatchSim or a non-empty list of them.")
    stats = RolloutStats()
    flights = []
    for x in sims:
        x.reset(np.random.default_rng(rng.integers(0, 2**63)))
        B, m = x.n_envs, x.n_uavs
        stats.uavs += B * m
        # (sim, neighbour table, cell each UAV left on its last step, dataset base ids)
        flights.append([x, np.asarray(x.grid.neighbors), np.full((B, m), -1, np.int64), None])
    for _ in range(max(x.max_cycles for x in sims) + 1):
        live = []
        for f in flights:
            x = f[0]
            if x.done.all():
                continue
            eps, uavs = np.nonzero(x.active)
            if len(eps) == 0:
                continue
            obs, mask8 = observations(x, eps, uavs, kind, local_size)
            labels, optimal = expert.labels(x, return_optimal=True)
            live.append(
                (f, eps, uavs, obs, mask8.astype(bool), labels[eps, uavs], optimal[eps, uavs])
            )
        if not live:
            break
        flown = None
        if act is not None and beta < 1.0:
            all_obs = live[0][3] if len(live) == 1 else np.concatenate([e[3] for e in live])
            all_mask = live[0][4] if len(live) == 1 else np.concatenate([e[4] for e in live])
            flown = np.asarray(act(all_obs, all_mask), dtype=np.int64).reshape(-1)
        start = 0
        for f, eps, uavs, obs, mask, exp_a, opt in live:
            x, nb, prev, base_ids = f
            n = len(eps)
            if flown is None:
                a = exp_a.copy()
            else:
                a = flown[start : start + n]
                mine = rng.random(n) >= beta
                stats.agree += int(opt[np.arange(n), a][mine].sum())
                stats.decisions += int(mine.sum())
                a = np.where(mine, a, exp_a)
            start += n
            weight = np.ones(n, np.float32)
            if guard_cycles:
                pos = x.position[eps, uavs]
                back = (nb[pos, a] == prev[eps, uavs]) & (prev[eps, uavs] >= 0)
                back &= ~opt[np.arange(n), a]  # going back is fine when it is optimal
                stats.cycles += int(back.sum())
                a = np.where(back, exp_a, a)
                weight[back] = cycle_weight
            if noise > 0.0:
                u = rng.random(mask.shape) * mask
                flip = rng.random(n) < noise
                a = np.where(flip & mask.any(1), u.argmax(1), a)
            if dataset is not None:
                if base_ids is None:  # the first observation of each UAV is its base
                    base_ids = f[3] = np.full((x.n_envs, x.n_uavs), -1, dtype=np.int64)
                    base_ids[eps, uavs] = dataset.add_bases(obs)
                dataset.add(obs, base_ids[eps, uavs], opt, mask, weight)
            full = np.zeros((x.n_envs, x.n_uavs), dtype=np.int64)
            full[eps, uavs] = np.where(a == INACTIVE, 0, a)
            prev[eps, uavs] = x.position[eps, uavs]
            stats.transitions += n
            x.step(full)
    stats.arrived = int(sum(int(np.asarray(x.arrived).sum()) for x in sims))
    return stats


# ================================================================================ training
@dataclass
class BCResult:
    """Loss per epoch and the final fraction of states whose most probable legal action is
    among the expert's optimal moves."""

    losses: list[float]
    accuracy: float


def _set_nll(logits: torch.Tensor, optimal: torch.Tensor) -> torch.Tensor:
    """-log sum_{a in optimal} pi(a) per row."""
    return torch.logsumexp(logits, 1) - torch.logsumexp(logits.masked_fill(~optimal, -1e9), 1)


def behaviour_cloning(
    policy: Any,
    states: NDArray[np.float32] | Dataset,
    expert_actions: NDArray[np.int64] | None = None,
    *,
    optimal: NDArray[np.bool_] | None = None,
    masks: NDArray[np.bool_] | None = None,
    weights: NDArray[np.float32] | None = None,
    epochs: int = 10,
    batch_size: int = 256,
    learning_rate: float = 3e-3,
    use_masks: bool = False,
    grouped: bool = True,
    seed: int = 0,
) -> BCResult:
    """Behaviour cloning of an SB3 actor-critic ``policy`` (trained in place).

    ``states`` is an (N, *obs) array or a :class:`Dataset` (which carries optimal sets, masks and
    weights). The loss is the cross-entropy on ``expert_actions`` (N,), or, given ``optimal``
    (N, D) bool, ``-log`` of the probability of the optimal set. ``use_masks`` applies the
    masks to the logits (for policies that act masked, as MaskablePPO does). With a Dataset
    and ``grouped``, minibatches take the states of a few maps at a time (maps in random
    order, states shuffled within), so the map-wide networks of :mod:`baselines.networks.planner_vin` run
    one value iteration per map of the batch, not one per state.
    """
    epochs = check_int("epochs", epochs, 1, hint="give the passes over the data")
    batch_size = check_int("batch_size", batch_size, 1, hint="give the minibatch size")
    learning_rate = check_real("learning_rate", learning_rate, 0.0, hint="give a step size > 0")
    groups = None
    if isinstance(states, Dataset):
        n = len(states)
        get = states.observations
        optimal, masks, weights = states.optimal, states.masks, states.weights
        groups = states.groups if grouped else None
    else:
        n = len(states)
        arr = np.asarray(states, dtype=np.float32)

        def get(rows):
            return arr[rows]

    if optimal is None:
        if expert_actions is None:
            raise ValueError("give expert_actions (N,) or optimal (N, D): the labels to imitate.")
        a = np.asarray(expert_actions, dtype=np.int64).reshape(-1)
        if len(a) != n:
            raise ValueError(f"expert_actions has {len(a)} entries for {n} states: give one each.")
        optimal = np.zeros((n, int(policy.action_space.n)), bool)
        optimal[np.arange(n), a] = True
    optimal = np.asarray(optimal, dtype=bool)
    if len(optimal) != n:
        raise ValueError(f"optimal has {len(optimal)} rows for {n} states: give one each.")
    w_all = np.ones(n, np.float32) if weights is None else np.asarray(weights, np.float32)
    torch.manual_seed(int(seed))  # minibatch order is numpy's; this seeds nothing else here
    rng = np.random.default_rng(seed)
    opt = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    policy.set_training_mode(True)
    losses = []
    for _ in range(epochs):
        order = rng.permutation(n)
        if groups is not None:  # maps in random order, states shuffled within each map
            rank = rng.permutation(int(groups.max()) + 1)[groups[order]]
            order = order[np.argsort(rank, kind="stable")]
        total, count = 0.0, 0.0
        for s in range(0, n, batch_size):
            rows = np.sort(order[s : s + batch_size])
            obs = torch.as_tensor(get(rows), device=policy.device)
            o = torch.as_tensor(optimal[rows])
            lg = policy_logits(policy, obs)
            if use_masks and masks is not None:
                lg = _masked(lg, torch.as_tensor(masks[rows]))
            w = torch.as_tensor(w_all[rows])
            loss = (w * _set_nll(lg, o)).sum() / w.sum().clamp(min=1e-9)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
            opt.step()
            total += float(loss.detach()) * len(rows)
            count += len(rows)
        losses.append(total / max(count, 1.0))
    policy.set_training_mode(False)
    acc_rows = np.arange(n) if n <= 20_000 else rng.choice(n, 20_000, replace=False)
    acts = policy_actions(
        policy, get(np.sort(acc_rows)), None if not use_masks else masks[np.sort(acc_rows)]
    )
    accuracy = float(optimal[np.sort(acc_rows), acts].mean())
    return BCResult(losses, accuracy)


@dataclass
class DAggerResult:
    """The aggregated dataset and one row per round (transitions, states, the policy's
    agreement with the expert on the states it visited before retraining, its rollout success,
    the 2-cycles broken, the BC accuracy after retraining)."""

    dataset: Dataset
    history: list[dict[str, float]] = field(default_factory=list)

    @property
    def transitions(self) -> int:
        """Environment transitions (UAV-steps) used by all rounds."""
        return int(sum(h["transitions"] for h in self.history))


def dagger(
    policy: Any,
    make_sim: Callable[[int], BatchSim],
    expert: PlannerExpert | None = None,
    rounds: int = 4,
    *,
    kind: str = "grid",
    local_size: int = 7,
    sims_per_round: int = 1,
    expert_noise: float = 0.1,
    beta0: float = 1.0,
    guard_cycles: bool = True,
    cycle_weight: float = 4.0,
    epochs: int = 5,
    batch_size: int = 256,
    learning_rate: float = 3e-3,
    use_masks: bool = False,
    budget: int | None = None,
    seed: int = 0,
    callback: Callable[[int, dict[str, float]], None] | None = None,
    lockstep: int = 64,
) -> DAggerResult:
    """DAgger: round 0 flies the expert (``beta0`` = 1, with ``expert_noise`` random moves),
    later rounds the current policy (its most probable legal move; guarded against 2-cycles);
    every visited state is labelled by ``expert`` and aggregated; the policy is retrained by
    :func:`behaviour_cloning` (set loss) after every round.

    ``make_sim(i)`` returns the i-th fresh :class:`BatchSim` (e.g. a new random map each call);
    ``sims_per_round`` of them are flown per round, up to ``lockstep`` at a time
    (:func:`rollout` flies them in lockstep). ``budget`` stops collecting once that many
    transitions were used; near it, fewer maps are flown at once, so it is passed by at most
    about one map's flights.
    """
    rounds = check_int("rounds", rounds, 1, hint="give the DAgger rounds")
    sims_per_round = check_int("sims_per_round", sims_per_round, 1, hint="give sims per round")
    lockstep = check_int("lockstep", lockstep, 1, hint="give the maps flown at once, >= 1")
    expert = expert or PlannerExpert()
    rng = np.random.default_rng(seed)
    data: Dataset | None = None
    result: DAggerResult | None = None
    k = 0
    used = 0
    per_sim = 0  # the most transitions of one map so far (its average over a group, rounded up)
    for r in range(rounds):
        stats = RolloutStats()
        left = sims_per_round
        while left > 0 and (budget is None or used < budget):
            # fly up to `lockstep` maps at once; near the budget, only as many as it still
            # covers at the largest number of transitions one map took so far (1 at first)
            group = min(left, lockstep)
            if budget is not None:
                group = min(group, max(1, (budget - used) // per_sim) if per_sim else 1)
            sims = [make_sim(k + j) for j in range(group)]
            k += group
            left -= group
            if data is None:
                shape = observations(
                    sims[0], np.zeros(1, np.int64), np.zeros(1, np.int64), kind, local_size
                )[0].shape[1:]
                data = Dataset(shape, sims[0].n_actions)
                result = DAggerResult(data)
            first = r == 0 and beta0 >= 1.0

            def act(obs, mask):
                return policy_actions(policy, obs, mask if use_masks else None)

            before = len(data)
            s = rollout(
                sims,
                None if first else act,
                expert,
                kind=kind,
                local_size=local_size,
                dataset=data,
                beta=beta0 if r == 0 else 0.0,
                noise=expert_noise if first else 0.0,
                guard_cycles=guard_cycles and not first,
                cycle_weight=cycle_weight,
                seed=rng,
            )
            per_sim = max(per_sim, -(-(len(data) - before) // group))
            used += s.transitions
            for f in ("transitions", "uavs", "arrived", "agree", "decisions", "cycles"):
                setattr(stats, f, getattr(stats, f) + getattr(s, f))
        assert data is not None and result is not None
        bc = behaviour_cloning(
            policy,
            data,
            epochs=epochs,
            batch_size=batch_size,
            learning_rate=learning_rate,
            use_masks=use_masks,
            seed=seed + r,
        )
        row = {
            "round": float(r),
            "transitions": float(stats.transitions),
            "states": float(len(data)),
            "agreement_visited": stats.agreement if stats.decisions else float("nan"),
            "rollout_success": stats.success,
            "cycles": float(stats.cycles),
            "bc_accuracy": bc.accuracy,
            "bc_loss": bc.losses[-1],
        }
        result.history.append(row)
        if callback is not None:
            callback(r, row)
        if budget is not None and used >= budget:
            break
    assert result is not None
    return result


# ================================================================================ PPO
def load_into_ppo(policy: Any, env: Any, algo: str = "ppo", **ppo_kwargs: Any):
    """A fresh PPO (or ``"maskable-ppo"``) model on ``env`` whose policy has ``policy`` 's weights.

    ``ppo_kwargs`` go to the PPO constructor (``policy_kwargs`` must build the same network,
    e.g. :func:`baselines.networks.planner_vin.planner_policy_kwargs`); the policy class is ``policy`` 's.
    """
    if algo == "ppo":
        from stable_baselines3 import PPO as cls
    elif algo == "maskable-ppo":
        from sb3_contrib import MaskablePPO as cls
    else:
        raise ValueError(f"algo={algo!r} is unknown: use 'ppo' or 'maskable-ppo'.")
    model = cls(type(policy), env, device="cpu", **ppo_kwargs)
    model.policy.load_state_dict(policy.state_dict())
    return model
