"""The scenario registry: :func:`register_scenario`, :func:`make_scenario`, :func:`scenario_names`.

The built-in scenarios are registered in one place, :mod:`uavthreat_env.scenarios.catalog`.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable

from ..scenario import Scenario, ScenarioError
from .files import load_scenario

__all__ = ["register_scenario", "unregister_scenario", "make_scenario", "scenario_names"]

_REGISTRY: dict[str, Callable[..., Scenario]] = {}


def register_scenario(
    name: str, factory: Callable[..., Scenario], *, overwrite: bool = False
) -> None:
    """Register ``factory(**kwargs) -> Scenario`` under ``name`` for :func:`make_scenario`."""
    if not isinstance(name, str) or not name or name.endswith(".npz"):
        raise ScenarioError(f"name={name!r} must be a non-empty string not ending in '.npz'.")
    if not callable(factory):
        raise ScenarioError(
            f"factory={factory!r} is not callable: give a function returning a Scenario."
        )
    if name in _REGISTRY and not overwrite:
        raise ScenarioError(
            f"scenario {name!r} is already registered: pass overwrite=True to replace it."
        )
    _REGISTRY[name] = factory


def unregister_scenario(name: str) -> Callable[..., Scenario]:
    """Remove ``name`` from the registry and return its factory (e.g. to undo a test's entry)."""
    if name not in _REGISTRY:
        raise ScenarioError(f"scenario {name!r} is not registered: known are {scenario_names()}.")
    return _REGISTRY.pop(name)


def scenario_names() -> list[str]:
    """Names known to :func:`make_scenario`, sorted."""
    return sorted(_REGISTRY)


def make_scenario(name: str, **kwargs) -> Scenario:
    """Build the registered scenario ``name`` with ``kwargs``, or load a ``.npz`` scenario file.

    Raises :class:`ScenarioError` for an unknown name (listing the known ones) or keyword
    arguments the factory does not take, :class:`ScenarioFileError` for a bad file.

    Examples
    --------
    >>> make_scenario("tiny").grid
    SquareGrid(rows=5, cols=7, connectivity=8, cell_size=1.0)
    """
    if isinstance(name, os.PathLike) or (isinstance(name, str) and name.endswith(".npz")):
        if kwargs:
            raise ScenarioError(
                f"scenario file {os.fspath(name)!r} takes no parameters, got {sorted(kwargs)}: "
                "parameters apply to named scenarios only."
            )
        return load_scenario(name)
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ScenarioError(
            f"scenario {name!r} is unknown: use one of {scenario_names()} or the path of a .npz scenario file."
        )
    factory = _REGISTRY[name]
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # builtins without a signature: let the call decide
        sig = None
    if sig is not None:
        params = sig.parameters
        takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
        unknown = sorted(set(kwargs) - set(params))
        if unknown and not takes_any:
            raise ScenarioError(
                f"scenario {name!r} takes no parameter(s) {unknown} (scenario parameters, "
                f"scenario_kwargs / --set): it accepts {sorted(params) or 'none'}."
            )
    scenario = factory(**kwargs)
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"the factory of scenario {name!r} returned {type(scenario).__name__}, not a Scenario."
        )
    return scenario
