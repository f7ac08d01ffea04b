"""The ranges of the training hyperparameters: one table for every engine that trains.

:data:`HP_RANGES` holds, per key, the values a run accepts: ``(lo, hi, integer, lo_open)``.
The PPO keys mean the same in stable-baselines3 and in the batched PPO
(:class:`~baselines.training.ppo_config.PPOConfig`); the DQN keys are SB3's; the imitation
keys are :data:`~baselines.training.train_config.IMITATION_DEFAULTS`. The bounds are what the
learners can run with: SB3 asserts ``n_steps * n_envs > 1`` and (advantages normalised)
``batch_size > 1``, torch's Adam refuses a negative step size, a discount of 0 or above 1 is
no discount, a probability lies in [0, 1]. :func:`check_setting` checks one value against a
row and raises :class:`SettingError`, which keeps the setting's key, so a command line can
name it by its flag (:meth:`SettingError.named`: ``--hp n_steps`` for
``hyperparameters['n_steps']``). Light on purpose: no torch, no stable-baselines3.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

from uavthreat_env.validation import MAX_STEPS, is_int, range_words

__all__ = ["HP_RANGES", "SB3_PPO_RANGES", "SEED_RANGE", "Range", "SettingError", "check_setting"]


class SettingError(ValueError):
    """A setting of a run that is refused: ``name=value`` and what is wrong and what to give.

    ``key`` is the hyperparameter's key (``"n_steps"``) when the setting is one, else None;
    :meth:`named` is the same message with another name for the setting (a flag).
    """

    def __init__(self, name: str, value: object, problem: str, key: str | None = None) -> None:
        self.name, self.value, self.problem, self.key = name, value, problem, key
        super().__init__(self.named(name))

    def named(self, name: str) -> str:
        """The message with the setting called ``name`` (e.g. ``"--hp n_steps"``)."""
        return f"{name}={self.value!r} {self.problem}"


class Range(NamedTuple):
    """The values of a setting: ``lo``..``hi`` (None: no bound), whole numbers if ``integer``,
    ``lo`` itself refused if ``lo_open``; ``what`` says what the value is (for the message)."""

    lo: float | None
    hi: float | None
    integer: bool = False
    lo_open: bool = False
    what: str = ""
    #: values accepted besides the range (SB3's ``gradient_steps=-1``: as many as env steps)
    special: tuple[int, ...] = ()

    def words(self) -> str:
        """``an int >= 1``, ``a real number in (0, 1]``, ..."""
        kind = "an int" if self.integer else "a real number"
        words = " ".join(w for w in (kind, range_words(self.lo, self.hi, self.lo_open)) if w)
        return words + "".join(f" or {v}" for v in self.special)


def _count(what: str, lo: int = 1) -> Range:
    return Range(lo, MAX_STEPS, True, what=what)


def _real(lo: float, hi: float | None, what: str, lo_open: bool = False) -> Range:
    return Range(lo, hi, False, lo_open, what)


#: The accepted values of every hyperparameter key of ``uavthreat train`` (any engine).
HP_RANGES: dict[str, Range] = {
    # PPO: SB3's PPO / MaskablePPO (the imitation algorithms' model too) and the batched PPO
    "n_steps": _count("steps per episode slot and rollout"),
    "batch_size": _count("the minibatch [transitions]"),
    "n_epochs": _count("passes over a rollout per update"),
    "learning_rate": _real(0.0, 10.0, "the Adam step size", lo_open=True),
    "gamma": _real(0.0, 1.0, "the discount per step", lo_open=True),
    "gae_lambda": _real(0.0, 1.0, "the GAE lambda"),
    "clip_range": _real(0.0, 10.0, "the PPO ratio clip"),
    "ent_coef": _real(0.0, 100.0, "the entropy bonus weight"),
    "vf_coef": _real(0.0, 100.0, "the value loss weight"),
    "max_grad_norm": _real(0.0, 1e6, "the gradient-norm clip"),
    "features_dim": _count("the CNN's dense width"),
    "temperature": _real(1e-6, 1e6, "the planner-vin actor's starting temperature"),
    "episodes_per_map": _count("episodes sharing a random map"),
    # DQN
    "buffer_size": _count("the replay buffer [transitions]"),
    "learning_starts": _count("transitions before learning starts", lo=0),
    "train_freq": _count("vector steps between updates"),
    "gradient_steps": _count("gradient steps per update; -1: one per env step")._replace(
        special=(-1,)
    ),
    "target_update_interval": _count("transitions between target updates"),
    "exploration_fraction": _real(0.0, 1.0, "the share of the run that epsilon decays over"),
    "exploration_final_eps": _real(0.0, 1.0, "the final epsilon, a probability"),
    # imitation (IMITATION_DEFAULTS)
    "rounds": _count("DAgger rounds"),
    "maps_per_round": _count("maps flown per round"),
    "episodes_first": _count("episodes per map in round 0"),
    "episodes_later": _count("episodes per map in later rounds"),
    "expert_noise": _real(0.0, 1.0, "the expert's share of random moves, a probability"),
    "bc_epochs": _count("cloning epochs per round"),
    "bc_learning_rate": _real(0.0, 10.0, "the cloning step size", lo_open=True),
    "bc_batch_size": _count("the cloning minibatch"),
    "expert_c": _real(0.0, None, "the expert's Eq. 7 per-move cost"),
    "expert_penalty": _real(0.0, None, "the team expert's §7 penalty"),
    "imitation_fraction": _real(0.0, 1.0, "the share of the budget given to cloning"),
}

#: The rows that differ for stable-baselines3's PPO and MaskablePPO: they assert
#: ``batch_size > 1`` (advantages normalised per minibatch, the default).
SB3_PPO_RANGES: dict[str, Range] = {
    "batch_size": HP_RANGES["batch_size"]._replace(
        lo=2, what="the minibatch [transitions], over which SB3's PPO normalises advantages"
    ),
}

#: A training seed: numpy's and SB3's seeding take 32-bit seeds.
SEED_RANGE = Range(0, 2**32 - 1, True, what="a training seed")


def check_setting(
    name: str, value: object, accepted: Range, hint: str = "", key: str | None = None
) -> int | float:
    """``value`` as an int (``accepted.integer``) or float within ``accepted``; else
    :class:`SettingError` naming ``name`` (and ``key``), the value, the range, what the value
    is and ``hint`` (e.g. the default).

    >>> check_setting("n_steps", 32, HP_RANGES["n_steps"])
    32
    >>> try:
    ...     check_setting("gamma", 2, HP_RANGES["gamma"], key="gamma")
    ... except SettingError as exc:
    ...     print(exc.named("--hp gamma"))
    --hp gamma=2 is out of range: give a real number in (0.0, 1.0] (the discount per step).
    """
    want = accepted.words()
    notes = "; ".join(n for n in (accepted.what, hint) if n)
    tail = f"give {want}" + (f" ({notes})" if notes else "")
    if accepted.integer:
        if not is_int(value):
            raise SettingError(name, value, f"is not an integer: {tail}.", key)
        v: int | float = int(value)  # type: ignore[arg-type]
    else:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise SettingError(name, value, f"is not a real number: {tail}.", key)
        v = float(value)
        if not math.isfinite(v):
            raise SettingError(name, value, f"is not finite: {tail}.", key)
    if v in accepted.special:
        return v
    lo, hi = accepted.lo, accepted.hi
    below = lo is not None and (v <= lo if accepted.lo_open else v < lo)
    if below or (hi is not None and v > hi):
        raise SettingError(name, value, f"is out of range: {tail}.", key)
    return v
