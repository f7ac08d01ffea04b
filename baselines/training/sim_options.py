"""Settings dataclasses that carry a :class:`~uavthreat_env.config.SimConfig` (``.sim``).

:class:`~baselines.training.train_config.TrainConfig` and
:class:`~baselines.training.rllib_engine.RLlibTrainConfig` hold their simulation options as one
SimConfig field ``sim``. Their constructors also take the SimConfig's fields and flat aliases
as keywords (overriding ``sim``), and :class:`FlatSimOptions` lets the flat names of earlier
versions (``config.n_uavs``, ``config.step_cost``, ``config.progress``, ...) be read from
``sim``. Light on purpose: imported by the RLlib engine, which must not need stable-baselines3.
"""

from __future__ import annotations

import dataclasses
from dataclasses import MISSING
from typing import Any

from uavthreat_env.config import SimConfig, option_names

__all__ = ["FLAT_OPTIONS", "FlatSimOptions", "init_with_sim"]

#: Flat attribute name -> the SimConfig attribute it reads (``progress`` is the potential).
FLAT_OPTIONS = {
    "n_uavs": "n_uavs",
    "observation": "observation",
    "local_size": "local_size",
    "reward": "reward",
    "k": "k",
    "step_cost": "step_cost",
    "progress_reward": "progress_reward",
    "progress": "progress_potential",
    "exposure_cost": "exposure_cost",
    "max_cycles": "max_cycles",
}


class FlatSimOptions:
    """Mixin: the flat option names of :data:`FLAT_OPTIONS` read ``self.sim``."""

    def __getattr__(self, name: str) -> Any:
        sim = self.__dict__.get("sim")
        if name in FLAT_OPTIONS and sim is not None:
            return getattr(sim, FLAT_OPTIONS[name])
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


def init_with_sim(
    obj: Any, default_sim: SimConfig, sim: SimConfig | None, kwargs: dict[str, Any]
) -> None:
    """``__init__`` of a frozen dataclass with a ``sim`` field: the other fields from
    ``kwargs`` (or their defaults), ``sim`` = ``sim`` (default ``default_sim``) overridden by
    the SimConfig options among ``kwargs``; then ``__post_init__``. Unknown names raise
    ``TypeError`` (as a generated ``__init__`` would)."""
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
        raise TypeError(f"{type(obj).__name__} got unknown fields {sorted(kwargs)}")
    object.__setattr__(
        obj, "sim", SimConfig.build(default_sim if sim is None else sim, **sim_options)
    )
    post = getattr(obj, "__post_init__", None)
    if post is not None:
        post()
