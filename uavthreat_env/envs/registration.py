"""Registrations of the environments with PettingZoo's and Gymnasium's registries.

Made on ``import uavthreat_env``; entry points are strings, so registering imports neither the
environments nor numba (Minigrid style: one loop over a table of presets), nor PettingZoo: its
ids are registered when PettingZoo is imported (:func:`register_envs`).

PettingZoo (``pettingzoo.make("parallel" | "aec", id)``), m UAVs:
``uavthreat/Paper-v0`` (§8 map), ``uavthreat/RandomAreas-v0``, ``uavthreat/Tiny-v0``.

Gymnasium (``gymnasium.make(id)``, ``gymnasium.make_vec(id, num_envs=N)``), one UAV, the
vector version on the batched simulator: ``uavthreat/UAVThreat-v0`` (§8 map),
``uavthreat/UAVThreat-RandomAreas-v0``, ``uavthreat/UAVThreat-Tiny-v0``.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any

__all__ = ["PRESETS", "PETTINGZOO_IDS", "GYMNASIUM_IDS", "register_envs"]

# preset name -> keyword arguments of the environments
PRESETS: dict[str, dict] = {
    "Paper": {"scenario": "paper"},
    "RandomAreas": {"scenario": "random-areas"},
    "Tiny": {"scenario": "tiny"},
}
PETTINGZOO_IDS = tuple(f"uavthreat/{name}-v0" for name in PRESETS)
GYMNASIUM_IDS = tuple(
    "uavthreat/UAVThreat-v0" if name == "Paper" else f"uavthreat/UAVThreat-{name}-v0"
    for name in PRESETS
)

_done = False


def register_envs() -> None:
    """Register every preset once (idempotent): the Gymnasium ids now; the PettingZoo ids now if
    PettingZoo is imported already, else as soon as it is imported (:class:`_AfterImport`), so
    that importing ``uavthreat_env`` or its Gymnasium envs never imports PettingZoo."""
    global _done
    if _done:
        return
    import gymnasium

    for gid, kwargs in zip(GYMNASIUM_IDS, PRESETS.values(), strict=True):
        if gid not in gymnasium.registry:
            gymnasium.register(
                id=gid,
                entry_point="uavthreat_env.envs.gym_env:UAVThreatEnv",
                vector_entry_point="uavthreat_env.envs.gym_env:UAVThreatVectorEnv",
                kwargs=dict(kwargs),
            )
    if "pettingzoo" in sys.modules:
        _register_pettingzoo(sys.modules["pettingzoo"])
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport())
    _done = True


def _register_pettingzoo(pettingzoo: ModuleType) -> None:
    if not hasattr(pettingzoo, "register"):  # pragma: no cover - a registry since PettingZoo 1.27
        return
    entries = (
        ("parallel", pettingzoo.parallel_registry, "parallel_env"),
        ("aec", pettingzoo.aec_registry, "env"),
    )
    for env_type, registry, factory in entries:
        for pid, kwargs in zip(PETTINGZOO_IDS, PRESETS.values(), strict=True):
            if pid not in registry:
                pettingzoo.register(
                    env_type,
                    pid,
                    entry_point=f"uavthreat_env.envs.pettingzoo_env:{factory}",
                    kwargs=dict(kwargs),
                )


class _AfterImport(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Registers the PettingZoo ids right after ``pettingzoo`` is imported (a post-import hook;
    PettingZoo's registry loads no entry points of other packages): finds ``pettingzoo`` with the
    other finders, runs its loader, registers, and takes itself off ``sys.meta_path``.

    It stays on ``sys.meta_path`` until the module is executed: a library that only probes for
    PettingZoo (``importlib.util.find_spec("pettingzoo")``, as optional dependencies are
    checked) must not take the hook away before the import it is waiting for."""

    def __init__(self) -> None:
        self._finding = False
        self._loader: Any = None

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname != "pettingzoo" or self._finding:
            return None
        self._finding = True  # the other finders' spec: find_spec below skips this one
        try:
            spec = importlib.util.find_spec(fullname)
        finally:
            self._finding = False
        if spec is None or spec.loader is None:
            return spec  # not installed: the import fails as it would without us
        self._loader = spec.loader
        spec.loader = self
        return spec

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        module.__loader__ = module.__spec__.loader = self._loader  # as if never wrapped
        self._loader.exec_module(module)
        _register_pettingzoo(module)
