"""Registrations of the environments with PettingZoo's and Gymnasium's registries.

Made on ``import uavthreat_env``; entry points are strings, so registering imports neither the
environments nor numba (Minigrid style: one loop over a table of presets).

PettingZoo (``pettingzoo.make("parallel" | "aec", id)``), m UAVs:
``uavthreat/Paper-v0`` (§8 map), ``uavthreat/RandomAreas-v0``, ``uavthreat/Tiny-v0``.

Gymnasium (``gymnasium.make(id)``, ``gymnasium.make_vec(id, num_envs=N)``), one UAV, the
vector version on the batched simulator: ``uavthreat/UAVThreat-v0`` (§8 map),
``uavthreat/UAVThreat-RandomAreas-v0``, ``uavthreat/UAVThreat-Tiny-v0``.
"""

from __future__ import annotations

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
    """Register every preset once (idempotent)."""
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
    try:
        import pettingzoo
    except ImportError:  # pragma: no cover - pettingzoo is a dependency; keep the core importable
        pettingzoo = None
    if pettingzoo is not None and hasattr(pettingzoo, "register"):  # registry since PettingZoo 1.27
        for pid, kwargs in zip(PETTINGZOO_IDS, PRESETS.values(), strict=True):
            if pid not in pettingzoo.parallel_registry:
                pettingzoo.register(
                    "parallel",
                    pid,
                    entry_point="uavthreat_env.envs.pettingzoo_env:parallel_env",
                    kwargs=dict(kwargs),
                )
            if pid not in pettingzoo.aec_registry:
                pettingzoo.register(
                    "aec",
                    pid,
                    entry_point="uavthreat_env.envs.pettingzoo_env:env",
                    kwargs=dict(kwargs),
                )
    _done = True
