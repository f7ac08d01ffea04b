"""uavthreat_env: the world of the project. Cell grids, threat probability maps (paper §3),
scenarios and the multi-UAV simulation.

- geometry and risk: :mod:`~uavthreat_env.grid`, :mod:`~uavthreat_env.risk` (Eq. 1, 2),
  :mod:`~uavthreat_env.kinematics`, :mod:`~uavthreat_env.validation`;
- what is true and what is believed: :mod:`~uavthreat_env.scenario`,
  :mod:`~uavthreat_env.scenarios`, :mod:`~uavthreat_env.threats`;
- the simulation: :mod:`~uavthreat_env.config` (:class:`SimConfig`), :mod:`~uavthreat_env.sim`
  (:class:`~uavthreat_env.sim.BatchSim`) with its typed state (:mod:`~uavthreat_env.sim_state`),
  set-up (:mod:`~uavthreat_env.sim_setup`), in-flight evidence (:mod:`~uavthreat_env.sim_evidence`),
  read-outs (:mod:`~uavthreat_env.sim_views`), checks (:mod:`~uavthreat_env.sim_checks`) and
  kernels, :mod:`~uavthreat_env.observations`, :mod:`~uavthreat_env.rewards`;
- mission success: :mod:`~uavthreat_env.exact`, :mod:`~uavthreat_env.report`,
  :mod:`~uavthreat_env.evaluation`, :mod:`~uavthreat_env.batch_evaluation`, and the one check
  of the paths they score (:mod:`~uavthreat_env.flight_paths`);
- files written completely or not at all: :mod:`~uavthreat_env.atomic`;
- the environments (PettingZoo, Gymnasium, TorchRL), their ids and rendering:
  :mod:`~uavthreat_env.envs`.
"""

from .config import REWARD_TERMS, SimConfig
from .envs.registration import register_envs
from .errors import SimError
from .grid import Grid, GridError, HexGrid, SquareGrid
from .risk import RISK_MODELS, RiskMap, RiskMapError, occupancy_posterior
from .scenario import MapEvent, Scenario, ScenarioError


def parallel_env(**kwargs):
    """The PettingZoo ParallelEnv (:class:`~uavthreat_env.envs.pettingzoo_env.UAVThreatParallelEnv`)."""
    from .envs.pettingzoo_env import (
        parallel_env as _parallel_env,  # lazy: keeps ``import uavthreat_env`` light
    )

    return _parallel_env(**kwargs)


def env(**kwargs):
    """The PettingZoo AEC env (``parallel_to_aec`` of :func:`parallel_env`)."""
    from .envs.pettingzoo_env import env as _env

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
