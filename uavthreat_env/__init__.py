"""uavthreat_env: the world of the project. Cell grids, threat probability maps (paper §3),
scenarios and the multi-UAV simulation."""

from .config import REWARD_TERMS, SimConfig
from .errors import SimError
from .grid import Grid, GridError, HexGrid, SquareGrid
from .registration import register_envs
from .risk import RISK_MODELS, RiskMap, RiskMapError, occupancy_posterior
from .scenario import MapEvent, Scenario, ScenarioError


def parallel_env(**kwargs):
    """The PettingZoo ParallelEnv (:class:`uavthreat_env.env.UAVThreatParallelEnv`)."""
    from .env import parallel_env as _parallel_env  # lazy: keeps ``import uavthreat_env`` light

    return _parallel_env(**kwargs)


def env(**kwargs):
    """The PettingZoo AEC env (``parallel_to_aec`` of :func:`parallel_env`)."""
    from .env import env as _env

    return _env(**kwargs)


register_envs()

__all__ = [
    "Grid",
    "GridError",
    "HexGrid",
    "SquareGrid",
    "RISK_MODELS",
    "RiskMap",
    "RiskMapError",
    "occupancy_posterior",
    "MapEvent",
    "Scenario",
    "ScenarioError",
    "parallel_env",
    "env",
    "register_envs",
    "SimConfig",
    "SimError",
    "REWARD_TERMS",
]
