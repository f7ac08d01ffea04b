"""uavthreat_env: the world of the project. Cell grids, threat probability maps (paper §3),
scenarios and the multi-UAV simulation."""

from .grid import Grid, GridError, HexGrid, SquareGrid
from .risk import RISK_MODELS, RiskMap, RiskMapError, occupancy_posterior
from .scenario import MapEvent, Scenario, ScenarioError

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
]
