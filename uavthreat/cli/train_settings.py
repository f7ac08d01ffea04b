"""The settings of ``uavthreat train``: ``--hp KEY=VALUE`` as an argparse type, and the configs
built from the arguments with a refused setting named by its flag (``--hp n_steps``,
``--seed``), not by the config's field."""

from __future__ import annotations

import argparse
from typing import Any, TypeVar

from baselines.training.hyperparameters import HP_RANGES, SettingError
from baselines.training.sim_options import RunConfig
from uavthreat.cli.args import parse_set

__all__ = ["NUMERIC_HYPERPARAMETERS", "SETTING_FLAGS", "build_config", "parse_hyperparameter"]

Config = TypeVar("Config", bound=RunConfig)

#: Hyperparameters that are numbers (what ``--hp`` checks early; others such as ``net_arch``
#: are passed on as given): the keys of the table of ranges, which the configs check.
NUMERIC_HYPERPARAMETERS = frozenset(HP_RANGES)
#: The flags of the run settings that a config refuses by name (:class:`SettingError`); a
#: hyperparameter is ``--hp KEY``.
SETTING_FLAGS = {"seed": "--seed"}


def build_config(cls: type[Config], **fields: Any) -> Config:
    """``cls(**fields)`` (a TrainConfig or PPOConfig); a setting it refuses is named by its flag
    (``--hp n_steps=0 ...``, ``--seed ...``), not by the config's field."""
    try:
        return cls(**fields)
    except SettingError as exc:
        flag = f"--hp {exc.key}" if exc.key else SETTING_FLAGS.get(exc.name, exc.name)
        raise SettingError(flag, exc.value, exc.problem, exc.key) from None


def parse_hyperparameter(text: str) -> tuple[str, object]:
    """argparse type of ``--hp KEY=VALUE``: VALUE read as JSON; a numeric hyperparameter
    (:data:`NUMERIC_HYPERPARAMETERS`) must be a number, named with the value in the error."""
    key, value = parse_set(text)
    if key in NUMERIC_HYPERPARAMETERS and (
        isinstance(value, bool) or not isinstance(value, (int, float))
    ):
        raw = text.partition("=")[2]
        raise argparse.ArgumentTypeError(
            f"--hp {key}={raw!r}: hyperparameter {key!r} is a number, got {raw!r}; give e.g. "
            f"--hp {key}={_HP_EXAMPLES.get(key, 0.5)}"
        )
    return key, value


_HP_EXAMPLES = {"gamma": 0.99, "learning_rate": 0.001, "n_steps": 32, "batch_size": 256}
