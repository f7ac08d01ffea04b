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

__all__ = ["init_with_sim"]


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
