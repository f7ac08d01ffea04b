"""Settings dataclasses that carry a :class:`~uavthreat_env.config.SimConfig` (``.sim``).

:class:`~baselines.training.train_config.TrainConfig` and
:class:`~baselines.training.rllib_engine.RLlibTrainConfig` hold their simulation options as one
SimConfig field ``sim``, read as ``config.sim.n_uavs``. Their constructors also take the
SimConfig's fields as keywords, which override ``sim``, as the environments' constructors do
(``TrainConfig(n_uavs=3)`` is ``TrainConfig(sim=TRAIN_SIM.replace(n_uavs=3))``). Light on
purpose: imported by the RLlib engine, which must not need stable-baselines3.
"""

from __future__ import annotations

import dataclasses
from dataclasses import MISSING
from typing import Any

from uavthreat_env.config import SimConfig, check_options, option_names

__all__ = ["check_seed_split", "init_with_sim"]


def check_seed_split(
    train_seeds: tuple[int, int] | None,
    eval_seeds: tuple[int, int] | None,
    scenario_kwargs: dict[str, Any],
    drop: str,
) -> None:
    """Check checked ``(lo, hi)`` seed ranges of training and held-out maps as a pair: both or
    neither, disjoint, and no fixed ``seed`` among ``scenario_kwargs`` (``drop`` ends that
    error: how the caller's user removes it)."""
    tr, ev = train_seeds, eval_seeds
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
    if tr is not None and "seed" in scenario_kwargs:
        raise ValueError(
            "scenario_kwargs has 'seed' and train_seeds is set: the maps' seeds come from "
            f"the seed ranges; {drop}."
        )


def init_with_sim(
    obj: Any, default_sim: SimConfig, sim: SimConfig | None, kwargs: dict[str, Any]
) -> None:
    """``__init__`` of a frozen dataclass with a ``sim`` field: the other fields from
    ``kwargs`` (or their defaults), ``sim`` = ``sim`` (default ``default_sim``) overridden by
    the SimConfig options among ``kwargs``; then ``__post_init__``. Unknown names raise
    :class:`~uavthreat_env.config.UnknownOptionError` (a ``TypeError``, as a generated
    ``__init__`` would raise)."""
    names = option_names()
    sim_options = {k: kwargs.pop(k) for k in list(kwargs) if k in names}
    for f in dataclasses.fields(obj):
        if f.name == "sim":
            continue
        if f.name in kwargs:
            value = kwargs.pop(f.name)
        elif f.default is not MISSING:
            value = f.default
        else:
            value = f.default_factory()  # type: ignore[misc]
        object.__setattr__(obj, f.name, value)
    if kwargs:
        fields = {f.name for f in dataclasses.fields(obj)}
        check_options(kwargs, fields | names, type(obj).__name__)
    object.__setattr__(
        obj, "sim", SimConfig.build(default_sim if sim is None else sim, **sim_options)
    )
    post = getattr(obj, "__post_init__", None)
    if post is not None:
        post()
