"""A native TorchRL environment: B batched episodes of m UAVs over one :class:`BatchSim`.

Optional (the ``interop`` extra: ``torchrl``, ``tensordict``); imported only when used, never by
``import uavthreat_env``. Where TorchRL's generic ``PettingZooWrapper`` steps one episode and
converts dicts per agent (tens of microseconds of Python per agent-step), this env steps all B
episodes with the simulator's kernels and hands TorchRL the numpy arrays as tensors without
copying them.

Data (one agent group ``"uav"``, the layout of ``PettingZooWrapper(..., use_mask=True)``, so
TorchRL's multi-agent modules and losses take it as they take a wrapped PettingZoo env):

=============================  ===============  =================================================
key                            shape            meaning
=============================  ===============  =================================================
``("uav", "observation")``     (B, m, *obs)     float32, the ``observation`` of
                                                :mod:`uavthreat_env.observations` (zeros once the
                                                UAV's flight has ended)
``("uav", "action_mask")``     (B, m, A)        bool legal actions (a finished UAV: only 0)
``("uav", "mask")``            (B, m)           bool, the UAV is still flying
``("uav", "action")``          (B, m)           int64 in [0, A) (Categorical; the spec's mask is
                                                kept up to date, so ``rand_action`` is legal);
                                                (B, m, 1) and one-hot (B, m, A) are read too;
                                                float, bool or complex actions are refused
``("uav", "reward")``          (B, m, 1)        float32, the simulator's reward (0 once finished)
``("uav", "info", "reward_*")`` (B, m, 1)       float32, each named reward term
                                                (``reward_arrival``, ``reward_step_cost``,
                                                ``reward_progress``, ``reward_exposure``;
                                                :data:`~uavthreat_env.config.REWARD_TERMS`),
                                                summing to the reward; 0 at a reset
                                                (``reward_terms=False`` leaves them out)
``("uav", "done" | ...)``      (B, m, 1)        per-UAV ``terminated`` / ``truncated`` / ``done``,
                                                raised at the step that ends its flight and kept
                                                until the episode's reset
``"done" | "terminated" ...``  (B, 1)           the episode ended (every UAV finished, or the time
                                                limit); ``terminated`` when no UAV was truncated
``"state"``                    (B, 2+m, r, c)   float32 global image for centralised critics
                                                (:func:`~.observations.batched_state`); ``with_state=False``
                                                leaves it out
=============================  ===============  =================================================

Episodes that end are reset by TorchRL's ``"_reset"`` mask (``step_and_maybe_reset``, the
collectors), one by one: the others go on. Free kinematics accept any action (a masked move
stays); turn-limited kinematics lose a UAV that takes a masked move (see :mod:`.sim`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ..config import REWARD_TERMS, SimConfig

# batched_state lives with the other observations (one implementation); re-exported here
from ..observations import ObservationBuilder, batched_state, observation_box
from ..scenario import Scenario
from ..sim import SimError
from ..validation import check_bool, check_choice, check_int
from .adapter import MASKED_TURNS, make_adapter_sim, replace_masked_turns

__all__ = ["UAVThreatTorchRLEnv", "batched_state", "GROUP", "TERM_KEYS"]

GROUP = "uav"  #: the name of the agent group
#: The keys of the reward terms under ``(GROUP, "info")``, as in the other adapters' infos.
TERM_KEYS = tuple(f"reward_{t}" for t in REWARD_TERMS)


class UAVThreatTorchRLEnv(EnvBase):
    """B episodes x m UAVs as one batched TorchRL ``EnvBase`` (module doc for the data).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or a registered name (``"paper"``, ``"random-areas"``, ``"tiny"``).
    num_envs : int
        Episodes stepped together, the batch size B.
    config : SimConfig, optional
        Simulation options; keyword ``options`` (any field of :class:`SimConfig`) override it
        (``n_uavs``, ``observation``, ``max_cycles``, ``reward``, ``kinematics``, ...).
    scenario_kwargs : dict, optional
        Parameters of a named scenario.
    with_state : bool
        Emit the ``"state"`` entry (costs (2 + m) rows x cols floats per episode and step).
    reward_terms : bool
        Emit the named reward terms ``("uav", "info", "reward_<term>")`` (the other adapters'
        info entries); ``False`` leaves them out for speed (they cost about 10-15% of the
        agent-steps/s without the ``"state"``: ``benchmarks/bench_interop.py``).
    seed : int, optional
        Seed of the simulator (also settable with ``env.set_seed``).
    device : str or torch.device
        ``"cpu"`` (the simulator runs there; other devices get a copy each step).
    masked_turns : {"crash", "replace"}
        Turn-limited kinematics: a masked relative move loses the UAV (``"crash"``, the
        simulator's rule), or is replaced by a legal one (``"replace"``: straight, else left,
        else right, not into a dead end if it can), for policies that ignore the mask
        (TorchRL's ``RandomPolicy``, the random steps of its batched envs).
    """

    batch_locked = True

    def __init__(
        self,
        scenario: Scenario | str = "paper",
        num_envs: int = 1,
        *,
        config: SimConfig | None = None,
        scenario_kwargs: dict[str, Any] | None = None,
        with_state: bool = True,
        reward_terms: bool = True,
        seed: int | None = None,
        device: str | torch.device = "cpu",
        masked_turns: str = "crash",
        **options: Any,
    ) -> None:
        B = check_int("num_envs", num_envs, 1, hint="give the batch size B", error=SimError)
        super().__init__(device=_check_device(device), batch_size=torch.Size([B]))
        with_state = check_bool("with_state", with_state, error=SimError)
        self.reward_terms = check_bool("reward_terms", reward_terms, error=SimError)
        self.masked_turns = str(
            check_choice("masked_turns", masked_turns, MASKED_TURNS, error=SimError)
        )
        self.sim = make_adapter_sim(
            scenario, B, config, options, scenario_kwargs,
            reward_terms=self.reward_terms, seed=seed, size_name="num_envs",
        )  # fmt: skip
        self.config = self.sim.config
        self.with_state = with_state
        s = self.sim
        self._replace_turns = self.masked_turns == "replace" and s.turn_limited
        m, A = s.n_uavs, s.n_actions
        self.n_agents, self.n_actions = m, A
        self._episodes = np.repeat(np.arange(B, dtype=np.int64), m)
        self._uavs = np.tile(np.arange(m, dtype=np.int64), B)
        self._term = np.zeros((B, m), dtype=bool)  # per-UAV flags, kept until the reset
        self._trunc = np.zeros((B, m), dtype=bool)
        self._all = np.ones(B, dtype=bool)
        self._pad_mask = np.zeros(A, dtype=np.int8)
        self._pad_mask[0] = 1
        # the legal actions now (the action spec's mask reads it; never handed out)
        self._mask_now = np.ones((B, m, A), dtype=bool)
        # before the specs, whose bounds are observation-sized: refuses sizes out of reach
        self._build_obs = ObservationBuilder(
            s,
            s.config.observation,
            s.config.local_size,
            states=B if with_state else 0,
            state_hint=" (with_state=False leaves them out)",
        )
        self._make_specs()
        self._action_leaf = self.full_action_spec[GROUP, "action"]

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        s, B, m, A = self.sim, self.batch_size[0], self.n_agents, self.n_actions
        box = observation_box(s.config.observation, s.grid, s.config.local_size, s.kinematics)
        low = torch.as_tensor(box.low).expand(B, m, *box.shape).clone()
        high = torch.as_tensor(box.high).expand(B, m, *box.shape).clone()
        dev = self.device
        # the reward terms as PettingZooWrapper puts a PettingZoo env's info: ("uav", "info", key)
        info = Composite(
            {name: Unbounded(shape=(B, m, 1), dtype=torch.float32) for name in TERM_KEYS},
            shape=(B, m),
        )
        group_obs = Composite(
            observation=Bounded(low, high, shape=(B, m, *box.shape), dtype=torch.float32),
            action_mask=Categorical(2, shape=(B, m, A), dtype=torch.bool),
            mask=Categorical(2, shape=(B, m), dtype=torch.bool),
            **({"info": info} if self.reward_terms else {}),
            shape=(B, m),
        )
        obs = {GROUP: group_obs}
        if self.with_state:
            g = s.grid
            obs["state"] = Bounded(0.0, 1.0, shape=(B, 2 + m, g.rows, g.cols), dtype=torch.float32)
        self.full_observation_spec = Composite(obs, shape=(B,), device=dev)
        self.full_action_spec = Composite(
            {GROUP: Composite(action=Categorical(A, shape=(B, m)), shape=(B, m))},
            shape=(B,),
            device=dev,
        )
        self.full_reward_spec = Composite(
            {GROUP: Composite(reward=Unbounded(shape=(B, m, 1)), shape=(B, m))},
            shape=(B,),
            device=dev,
        )
        flags = ("done", "terminated", "truncated")
        self.full_done_spec = Composite(
            {
                **{f: Categorical(2, shape=(B, 1), dtype=torch.bool) for f in flags},
                GROUP: Composite(
                    {f: Categorical(2, shape=(B, m, 1), dtype=torch.bool) for f in flags},
                    shape=(B, m),
                ),
            },
            shape=(B,),
            device=dev,
        )

    # ------------------------------------------------------------------ data
    def _tensor(self, a: NDArray) -> torch.Tensor:
        t = torch.from_numpy(a)  # shares the fresh numpy array: no copy on the CPU
        return t if self.device.type == "cpu" else t.to(self.device)

    def _observe(
        self, episodes: NDArray[np.int64] | None
    ) -> tuple[NDArray, NDArray, NDArray | None]:
        """Observations (N, m, *obs), masks (N, m, A) bool and states of ``episodes`` (all)."""
        s, m = self.sim, self.n_agents
        if episodes is None:
            eps, uavs = self._episodes, self._uavs
        else:
            eps, uavs = np.repeat(episodes, m), np.tile(np.arange(m, dtype=np.int64), len(episodes))
        obs, mask = self._build_obs(eps, uavs)
        ended = self._term | self._trunc
        finished = ended.reshape(-1) if episodes is None else ended[eps, uavs]
        if finished.any():  # finished UAVs observe zeros and may take only action 0
            obs[finished] = 0.0
            mask[finished] = self._pad_mask
        N = len(eps) // m
        state = batched_state(s, episodes) if self.with_state else None
        return obs.reshape(N, m, *obs.shape[1:]), mask.reshape(N, m, -1).astype(bool), state

    def _output(
        self,
        reward: NDArray[np.float64] | None,
        terms: NDArray[np.float64] | None = None,
        reset=None,
    ) -> TensorDict:
        """The TensorDict of every episode, or after a partial reset (``reset`` (B,) bool) one
        whose observations are filled for the reset episodes only: TorchRL's ``reset`` keeps the
        other episodes' entries of its input (``_update_during_reset``), never these. ``terms``
        (T, B, m): the step's reward terms (zeros at a reset)."""
        s = self.sim
        B, m = self.batch_size[0], self.n_agents
        if reset is None:
            obs, mask_b, state = self._observe(None)
            self._mask_now[:] = mask_b
        else:
            idx = np.flatnonzero(reset)
            obs = np.zeros((B, m, *self._build_obs.shape), dtype=np.float32)
            mask_b = np.zeros((B, m, self.n_actions), dtype=bool)
            g = s.grid
            state = np.zeros((B, 2 + m, g.rows, g.cols), np.float32) if self.with_state else None
            if idx.size:  # an all-False _reset resets nothing
                o, mk, st = self._observe(idx)
                obs[idx] = o
                mask_b[idx] = mk
                self._mask_now[idx] = mk
                if state is not None:
                    state[idx] = st
        self._action_leaf.update_mask(torch.from_numpy(self._mask_now.copy()))
        group = {
            "observation": self._tensor(obs),
            "action_mask": self._tensor(mask_b),
            "mask": self._tensor(s.active.copy()),
            "terminated": self._tensor(self._term[..., None].copy()),
            "truncated": self._tensor(self._trunc[..., None].copy()),
            "done": self._tensor((self._term | self._trunc)[..., None]),
        }
        if reward is not None:
            group["reward"] = self._tensor(reward.astype(np.float32)[..., None])
        if self.reward_terms:
            values = (
                np.zeros((len(TERM_KEYS), B, m, 1), np.float32)
                if terms is None
                else terms.astype(np.float32)[..., None]
            )
            group["info"] = {name: self._tensor(values[k]) for k, name in enumerate(TERM_KEYS)}
        done = s.done.copy()
        term = done & self._term.all(axis=1)
        out: dict[str, Any] = {
            GROUP: TensorDict(group, batch_size=(B, m), device=self.device),
            "done": self._tensor(done[:, None]),
            "terminated": self._tensor(term[:, None]),
            "truncated": self._tensor((done & ~term)[:, None]),
        }
        if state is not None:
            out["state"] = self._tensor(state)
        return TensorDict(out, batch_size=(B,), device=self.device)

    # ------------------------------------------------------------------ EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDict:
        B = self.batch_size[0]
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is None:
            which = self._all
        else:
            if (
                not isinstance(reset, torch.Tensor)
                or reset.dtype != torch.bool
                or tuple(reset.shape) not in ((B,), (B, 1))
            ):
                shape, dtype = getattr(reset, "shape", ()), getattr(reset, "dtype", type(reset))
                raise SimError(
                    f"_reset has shape {tuple(shape)} and dtype {dtype}: give a ({B}, 1) bool "
                    "tensor, True for the episodes to reset."
                )
            which = reset.reshape(B).cpu().numpy()
        self.sim.reset_episodes(which.copy())
        self._term[which] = False
        self._trunc[which] = False
        return self._output(None, None, None if reset is None else which)

    def _actions(self, tensordict: TensorDictBase) -> NDArray:
        """The (B, m) integer actions of ``tensordict``: indices (B, m) or (B, m, 1), or one-hot
        (B, m, A) rows with a single 1; a missing entry, another shape or a float, bool or
        complex index is refused (never truncated)."""
        B, m, A = self.batch_size[0], self.n_agents, self.n_actions
        key = (GROUP, "action")
        want = f"give ({B}, {m}) int64 actions in [0, {A}) or one-hot ({B}, {m}, {A}) rows"
        a = tensordict.get(key, None)
        if not isinstance(a, torch.Tensor):
            raise SimError(f"tensordict has no {key!r} tensor (got {type(a).__name__}): {want}.")
        shape = tuple(a.shape)
        if shape == (B, m, A):
            hot = a.detach().cpu()
            if hot.is_complex():
                bad = torch.ones(B, m, dtype=torch.bool)
            else:
                bad = ~(((hot == 0) | (hot == 1)).all(-1) & (hot.sum(-1) == 1))
            if bad.any():
                b, i = map(int, torch.nonzero(bad)[0])
                raise SimError(
                    f"action {hot[b, i].tolist()} for UAV {i} of episode {b} is not one-hot "
                    f"(one 1, the rest 0): {want}."
                )
            return hot.to(torch.int8).argmax(-1).numpy()
        if shape not in ((B, m), (B, m, 1)):
            raise SimError(f"tensordict[{key!r}] has shape {shape}: {want}.")
        if a.dtype == torch.bool or a.is_floating_point() or a.is_complex():
            raise SimError(
                f"action {a.reshape(B, m)[0, 0].item()!r} for UAV 0 of episode 0 has dtype "
                f"{a.dtype}: {want} (a float, bool or complex action is not rounded to a move)."
            )
        return a.reshape(B, m).cpu().numpy()

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        s = self.sim
        a = self._actions(tensordict)
        if a.dtype != np.int64:
            a = a.astype(np.int64)
        if a.min() < 0 or a.max() >= self.n_actions:
            bad = s.active & ((a < 0) | (a >= self.n_actions))
            if bad.any():
                b, i = map(int, np.argwhere(bad)[0])
                raise SimError(
                    f"action {int(a[b, i])} for UAV {i} of episode {b} is outside "
                    f"Discrete({self.n_actions}): give ints in [0, {self.n_actions})."
                )
        a = np.ascontiguousarray(np.where(s.active, a, 0))
        if self._replace_turns:
            replace_masked_turns(s, a, self._mask_now, s.active)
        res = s.step_trusted(a, self._all)
        self._term |= res.terminated
        self._trunc |= res.truncated
        return self._output(res.reward, res.reward_terms)

    def _set_seed(self, seed: int | None) -> None:
        self.sim.reset(seed)
        self._term[:] = False
        self._trunc[:] = False


def _check_device(device: object) -> torch.device:
    """``device`` as a ``torch.device`` this machine can hold data on; else a SimError."""
    hint = "give 'cpu' (the simulator runs there) or a device this machine has"
    try:
        dev = torch.device(device)  # type: ignore[arg-type]
        torch.empty(0, device=dev)
    except (RuntimeError, AssertionError, TypeError, ValueError) as exc:  # no CUDA, no device
        raise SimError(f"device={device!r} is not usable here ({exc}): {hint}.") from None
    if dev.type == "meta":
        raise SimError(f"device={device!r} holds no data: {hint}.")
    return dev
