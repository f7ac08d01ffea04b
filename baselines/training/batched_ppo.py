"""PPO, IPPO and MAPPO on B >= 1024 batched episodes, in-process: :class:`BatchedPPO`.

Rollouts step :class:`~baselines.training.rollouts.RolloutEnv` (the batched simulator, all N = B m
agent slots per call) and a batched torch policy (:class:`~baselines.training.ppo_networks.
ActorCritic`): there is no per-episode Python in the loop. Each update is PPO as in
stable-baselines3 (``benchmarks/bench_ppo_parity.py`` checks the learning curves against SB3's):

* **GAE** (lambda) over the T steps of each slot; the trace is cut where a flight ends.
  **Termination** (arrival, loss) bootstraps 0; **truncation** (the time limit ``max_cycles``)
  bootstraps from the value of the truncated state (its observation, or for MAPPO its global
  state, taken before the reset), as SB3 does with ``terminal_observation``; the end of a
  rollout bootstraps from the value of the next observation.
* **Finished UAVs**: a UAV that arrived or was lost before its team is not flying; its slot's
  steps do not enter the loss, nor count as trained agent-steps.
* **Loss**: clipped surrogate ``-min(r A, clip(r, 1 - eps, 1 + eps) A)`` with the advantages
  normalised per minibatch, ``vf_coef`` x mean squared value error, ``-ent_coef`` x entropy;
  Adam (eps 1e-5), gradient norm clipped to ``max_grad_norm``; ``n_epochs`` passes of random
  minibatches of ``batch_size`` flying agent-steps.
* **Action masking** (``mask_actions``): the logits of moves the observation's ``action_mask``
  forbids are set to a large negative number before sampling and in the loss, so a masked move
  has probability 0 (``exp(-1e9)`` underflows) and is never sampled.
* ``loss_impl="torchrl"`` computes the same update with TorchRL's ``ClipPPOLoss`` and
  ``vec_generalized_advantage_estimate`` (:mod:`baselines.training.torchrl_loss`).

The budget ``timesteps`` counts trained agent-steps (flying UAV-steps): :meth:`BatchedPPO.learn`
stops after the rollout that reaches it, so the count exceeds it by less than one rollout.
:func:`baselines.training.ppo_run.train_ppo` adds evaluation, logs and the run directory.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch

from baselines.training.ppo_config import PPOConfig
from baselines.training.ppo_networks import make_network, masked_logits
from baselines.training.rollouts import RolloutEnv

__all__ = ["BatchedPPO", "gae", "make_rollout_env"]


def gae(
    reward: torch.Tensor,
    value: torch.Tensor,
    next_value: torch.Tensor,
    done: torch.Tensor,
    terminated: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns (T, N) by GAE(lambda).

    ``next_value[t]`` is V of the state after step t (the truncated state's value where the flight
    was truncated); ``terminated`` zeroes it; ``done`` (terminated or truncated) cuts the trace.
    """
    T = reward.shape[0]
    nv = torch.where(terminated, torch.zeros_like(next_value), next_value)
    delta = reward + gamma * nv - value
    cont = (~done).to(reward.dtype) * (gamma * lam)
    adv = torch.empty_like(reward)
    last = torch.zeros_like(reward[0])
    for t in range(T - 1, -1, -1):
        last = delta[t] + cont[t] * last
        adv[t] = last
    return adv, adv + value


def make_rollout_env(config: PPOConfig, n_episodes: int | None = None, seed: int | None = None):
    """The training :class:`RolloutEnv` of ``config`` (random maps from ``train_seeds``)."""
    return RolloutEnv(
        config.scenario,
        config.n_episodes if n_episodes is None else n_episodes,
        config.train_sim(),
        map_seeds=config.train_seeds,
        scenario_kwargs=config.scenario_kwargs,
        episodes_per_map=config.episodes_per_map,
        map_steps=config.map_steps,
        with_state=config.centralised,
        seed=config.seed if seed is None else seed,
    )


class BatchedPPO:
    """The trainer (module doc): ``BatchedPPO(config).learn(steps)``; ``.model`` the network."""

    def __init__(self, config: PPOConfig, env: RolloutEnv | None = None) -> None:
        self.config = c = config
        torch.set_num_threads(c.torch_threads or 1)
        torch.manual_seed(c.seed)
        self.env = env if env is not None else make_rollout_env(c)
        e = self.env
        self.model = make_network(c, e.obs_shape, e.n_actions, e.state_shape, e.m)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=c.learning_rate, eps=1e-5)
        self.generator = torch.Generator().manual_seed(c.seed)
        self.agent_steps = 0  # trained (flying) agent-steps
        self.slot_steps = 0  # agent slots stepped, flying or not
        self.updates = 0
        self.episodes = 0
        self.successes = 0
        self.stats: dict[str, float] = {}
        self.uav = torch.from_numpy(e.uav_index)
        self._episode_of = torch.arange(e.N) // e.m
        self._torchrl = None
        if c.loss_impl == "torchrl":
            from baselines.training.torchrl_loss import TorchRLPPOLoss

            self._torchrl = TorchRLPPOLoss(self.model, c)
        T, N = c.n_steps, e.N
        self.buf = {
            # images are kept channels-last, (H, W, C) per slot: a minibatch gathered from them is
            # a channels-last NCHW view (permute, no copy), the CNN's fast layout; converting
            # NCHW minibatches cost more than the convolutions (benchmarks/bench_training.py)
            "obs": torch.zeros((T, N, *self._layout(e.obs_shape))),
            "mask": torch.ones((T, N, e.n_actions), dtype=torch.bool),
            "action": torch.zeros((T, N), dtype=torch.int64),
            "logp": torch.zeros((T, N)),
            "value": torch.zeros((T, N)),
            "next_value": torch.zeros((T, N)),
            "reward": torch.zeros((T, N)),
            "flying": torch.zeros((T, N), dtype=torch.bool),
            "terminated": torch.zeros((T, N), dtype=torch.bool),
            "done": torch.zeros((T, N), dtype=torch.bool),
        }
        if c.centralised:
            self.buf["state"] = torch.zeros((T, e.B, *e.state_shape))

    # ------------------------------------------------------------------ layout
    @staticmethod
    def _layout(shape: tuple[int, ...]) -> tuple[int, ...]:
        return (*shape[1:], shape[0]) if len(shape) == 3 else shape

    @staticmethod
    def _to_layout(x: torch.Tensor) -> torch.Tensor:
        return x.permute(0, 2, 3, 1) if x.dim() == 4 else x

    @staticmethod
    def _as_nchw(x: torch.Tensor) -> torch.Tensor:
        return x.permute(0, 3, 1, 2) if x.dim() == 4 else x

    # ------------------------------------------------------------------ acting
    def _state_per_slot(self, state: torch.Tensor | None) -> torch.Tensor | None:
        return None if state is None else state.repeat_interleave(self.env.m, dim=0)

    @torch.no_grad()
    def _act(self, obs, mask, state):
        logits, value = self.model(obs, self._state_per_slot(state), self.uav)
        logits = masked_logits(logits, mask if self.config.mask_actions else None)
        u = torch.rand(logits.shape, generator=self.generator).clamp_(1e-12, 1.0)
        action = (logits - torch.log(-torch.log(u))).argmax(dim=-1)  # Gumbel-max: a sample
        logp = torch.log_softmax(logits, dim=-1).gather(1, action[:, None]).squeeze(1)
        return action, logp, value

    def collect(self) -> None:
        """One rollout of T steps of every slot into the buffers."""
        c, e, b = self.config, self.env, self.buf
        for t in range(c.n_steps):
            b["obs"][t].copy_(self._to_layout(torch.from_numpy(e.obs)))
            b["mask"][t].copy_(torch.from_numpy(e.mask))
            state = None
            if e.state is not None:
                b["state"][t].copy_(torch.from_numpy(e.state))
                state = b["state"][t]
            action, logp, value = self._act(self._as_nchw(b["obs"][t]), b["mask"][t], state)
            b["action"][t], b["logp"][t], b["value"][t] = action, logp, value
            out = e.step(action.numpy())
            b["reward"][t].copy_(torch.from_numpy(out.reward))
            b["flying"][t].copy_(torch.from_numpy(out.flying))
            b["terminated"][t].copy_(torch.from_numpy(out.terminated))
            b["done"][t].copy_(torch.from_numpy(out.terminated | out.truncated))
            b["next_value"][t].zero_()
            if len(out.truncated_slots):  # bootstrap from the truncated state (module doc)
                slots = torch.from_numpy(out.truncated_slots)
                fs = None if out.final_state is None else torch.from_numpy(out.final_state)
                with torch.no_grad():
                    v = self.model.value(torch.from_numpy(out.final_obs), fs, self.uav[slots])
                b["next_value"][t, slots] = v
            self.agent_steps += int(out.flying.sum())
            self.slot_steps += e.N
            self.episodes += out.episode_done
            self.successes += out.episode_success
            self._episode_successes += out.episode_success
            self._episode_count += out.episode_done
        # next_value of step t is the value of step t + 1's observation unless the flight ended
        with torch.no_grad():
            obs = torch.from_numpy(e.obs)
            st = None if e.state is None else torch.from_numpy(e.state)
            last = self.model.value(obs, self._state_per_slot(st), self.uav)
        following = torch.cat([b["value"][1:], last[None]], dim=0)
        trunc = b["done"] & ~b["terminated"]
        b["next_value"].copy_(torch.where(trunc, b["next_value"], following))

    # ------------------------------------------------------------------ learning
    def advantages(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(advantages, returns) of the buffered rollout, (T, N)."""
        b, c = self.buf, self.config
        if self._torchrl is not None:
            return self._torchrl.advantages(b, c.gamma, c.gae_lambda)
        return gae(
            b["reward"],
            b["value"],
            b["next_value"],
            b["done"],
            b["terminated"],
            c.gamma,
            c.gae_lambda,
        )

    def _minibatch_loss(self, mb: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict]:
        c = self.config
        if self._torchrl is not None:
            return self._torchrl.loss(mb)
        logits, value = self.model(mb["obs"], mb.get("state"), mb["uav"])
        logits = masked_logits(logits, mb["mask"] if c.mask_actions else None)
        logp_all = torch.log_softmax(logits, dim=-1)
        logp = logp_all.gather(1, mb["action"][:, None]).squeeze(1)
        entropy = -(logp_all.exp() * logp_all).sum(-1)
        adv = mb["advantage"]
        if c.normalize_advantage and len(adv) > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        log_ratio = logp - mb["logp"]
        ratio = log_ratio.exp()
        pg = -torch.min(adv * ratio, adv * ratio.clamp(1 - c.clip_range, 1 + c.clip_range)).mean()
        v_loss = torch.nn.functional.mse_loss(value, mb["return"])
        ent = entropy.mean()
        loss = pg + c.vf_coef * v_loss - c.ent_coef * ent
        with torch.no_grad():
            kl = ((ratio - 1) - log_ratio).mean()
            clipped = ((ratio - 1).abs() > c.clip_range).float().mean()
        info = {"policy_loss": pg, "value_loss": v_loss, "entropy": ent, "approx_kl": kl}
        return loss, {**info, "clip_fraction": clipped}

    def update(self) -> dict[str, float]:
        """``n_epochs`` passes of minibatches over the flying agent-steps of the rollout."""
        c, b = self.config, self.buf
        adv, ret = self.advantages()
        flat = b["flying"].reshape(-1).nonzero().squeeze(1)
        K = len(flat)
        if K == 0:
            return {}
        N = self.env.N
        data = {
            "obs": b["obs"].reshape(-1, *b["obs"].shape[2:]),  # NCHW views made per minibatch
            "mask": b["mask"].reshape(-1, b["mask"].shape[-1]),
            "action": b["action"].reshape(-1),
            "logp": b["logp"].reshape(-1),
            "advantage": adv.reshape(-1),
            "return": ret.reshape(-1),
            "value": b["value"].reshape(-1),
        }
        sums: dict[str, float] = {}
        n = 0
        self.model.train()
        for _ in range(c.n_epochs):
            perm = flat[torch.randperm(K, generator=self.generator)]
            for start in range(0, K, c.batch_size):
                idx = perm[start : start + c.batch_size]
                mb = {k: v.index_select(0, idx) for k, v in data.items()}
                mb["obs"] = self._as_nchw(mb["obs"])
                mb["uav"] = self.uav[idx % N]
                if "state" in b:
                    t, slot = idx // N, idx % N
                    mb["state"] = b["state"][t, self._episode_of[slot]]
                loss, info = self._minibatch_loss(mb)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.model.parameters(), c.max_grad_norm)
                self.optimizer.step()
                for k, v in info.items():
                    sums[k] = sums.get(k, 0.0) + float(v.detach())
                n += 1
        self.updates += 1
        v, r = data["value"][flat], data["return"][flat]
        var = float(r.var()) if K > 1 else 0.0
        stats = {k: s / n for k, s in sums.items()}
        stats["explained_variance"] = 1.0 - float((r - v).var()) / var if var > 0 else 0.0
        return stats

    def learn(
        self,
        agent_steps: int,
        callback: Callable[[BatchedPPO], Any] | None = None,
    ) -> BatchedPPO:
        """Train until ``self.agent_steps`` reaches ``agent_steps`` (a total, not an increment);
        ``callback(self)`` after every update."""
        while self.agent_steps < agent_steps:
            self._episode_successes = self._episode_count = 0
            t0 = time.perf_counter()
            self.collect()
            t1 = time.perf_counter()
            stats = self.update()
            t2 = time.perf_counter()
            rollout_steps = int(self.buf["flying"].sum())
            stats.update(
                rollout_seconds=t1 - t0,
                update_seconds=t2 - t1,
                agent_steps_per_second=rollout_steps / max(t2 - t0, 1e-9),
                train_success=(
                    self._episode_successes / self._episode_count
                    if self._episode_count
                    else float("nan")
                ),
                train_episodes=float(self._episode_count),
                reward_per_step=float(self.buf["reward"][self.buf["flying"]].mean())
                if rollout_steps
                else 0.0,
            )
            self.stats = stats
            if callback is not None:
                callback(self)
        return self

    _episode_successes = 0
    _episode_count = 0

    # ------------------------------------------------------------------ policy
    def policy(self, deterministic: bool = True, seed: int | None = 0):
        """A :class:`~baselines.training.ppo_policy.BatchedPPOPolicy` of the current network."""
        from baselines.training.ppo_policy import BatchedPPOPolicy

        return BatchedPPOPolicy(self.model, self.config, deterministic=deterministic, seed=seed)
