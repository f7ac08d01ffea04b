"""Scenario parameters given by name (``--set KEY=VALUE``, a sweep file's ``scenario_kwargs``):
checked against the scenario factory's signature before anything runs."""

from __future__ import annotations

import inspect
import math
import reprlib
import types
import typing
from collections.abc import Mapping
from typing import Any

from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import BUILTIN_SCENARIOS, make_scenario
from uavthreat_env.validation import is_int

__all__ = ["short_repr", "check_scenario_params", "build_scenario"]


def short_repr(value: object, limit: int = 80) -> str:
    """``repr(value)`` cut to about ``limit`` characters, for error messages about user input."""
    r = reprlib.Repr()
    r.maxstring = r.maxother = limit
    r.maxlevel, r.maxlist, r.maxdict, r.maxtuple = 3, 6, 6, 6
    text = r.repr(value)
    return text if len(text) <= limit + 20 else text[:limit] + "...'"


def _conforms(value: object, hint: Any) -> bool:
    """Whether a JSON value fits a factory's annotation (int, float, str, bool, tuples, unions)."""
    if hint is Any or hint is inspect.Parameter.empty:
        return True
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return is_int(value)
    if hint is float:
        return (is_int(value) or isinstance(value, float)) and math.isfinite(value)
    if hint is str:
        return isinstance(value, str)
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_conforms(value, arm) for arm in typing.get_args(hint))
    if origin is tuple:
        arms = typing.get_args(hint)
        if not isinstance(value, (list, tuple)):
            return False
        if len(arms) == 2 and arms[1] is Ellipsis:
            return all(_conforms(v, arms[0]) for v in value)
        return len(value) == len(arms) and all(
            _conforms(v, a) for v, a in zip(value, arms, strict=True)
        )
    return True  # an annotation this check does not know: the factory decides


def _leaves(value: object) -> list:
    if isinstance(value, (list, tuple)):
        return [x for v in value for x in _leaves(v)]
    return [value]


def _hint_words(hint: Any) -> str:
    words = {int: "an int", float: "a finite number", str: "a string", bool: "true or false"}
    if hint in words:
        return words[hint]
    if hint is type(None):
        return "null"
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_hint_words(a) for a in typing.get_args(hint))
    if origin is tuple:
        arms = typing.get_args(hint)
        if arms and all(a is int for a in arms):
            return f"a list of {len(arms)} ints such as {[3, 4, 5, 6][: len(arms)]}"
    return str(hint)


def check_scenario_params(name: str, params: Mapping[str, object], prefix: str = "--set ") -> None:
    """Refuse parameters of a built-in scenario whose type does not fit its factory's signature.

    The factories check ranges (``rows >= 1``, a probability in ``(0, 1]``, ...); this check
    turns a value of the wrong kind (``origin=5`` for a ``(row, col)`` pair, ``walls=3`` for a
    flag, ``p_max=NaN``) into a ``ValueError`` naming the parameter, before the factory sees it.
    Scenarios registered by users and ``.npz`` files are not checked here. ``prefix`` starts
    the name of a parameter in the message (``--set rows=...``, ``scenarios[0].params.rows=...``).
    """
    factory = BUILTIN_SCENARIOS.get(name)
    if factory is None:
        return
    hints = typing.get_type_hints(factory)
    for key, value in params.items():
        hint = hints.get(key, Any)
        if not _conforms(value, hint):
            raise ValueError(
                f"{prefix}{key}={short_repr(value)}: scenario {name!r} takes {key} as "
                f"{_hint_words(hint)}."
            )
        # sizes and counts become numpy int64 (a seed may be any size)
        if key != "seed" and any(is_int(v) and abs(v) >= 2**63 for v in _leaves(value)):
            raise ValueError(
                f"{prefix}{key}={short_repr(value)}: scenario {name!r} takes no integer beyond "
                "64 bits: give a smaller number."
            )


def build_scenario(name: str, params: Mapping[str, object], prefix: str = "--set ") -> Scenario:
    """:func:`~uavthreat_env.scenarios.make_scenario` after :func:`check_scenario_params`."""
    check_scenario_params(name, params, prefix)
    return make_scenario(name, **params)
