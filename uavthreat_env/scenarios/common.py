"""Helpers shared by the scenario generators: the risk model, the grid kind and the seed.

Public within the package (every generator module imports them); users normally go through the
generators' own arguments.
"""

from __future__ import annotations

import numpy as np

from ..grid import Grid, HexGrid, SquareGrid
from ..risk import RISK_MODELS
from ..scenario import ScenarioError
from ..validation import as_generator, check_choice

__all__ = ["GRID_KINDS", "check_model", "make_grid", "scenario_rng"]

GRID_KINDS = ("square8", "square4", "hex")


def check_model(model: object) -> str:
    """``model`` if it is one of :data:`~uavthreat_env.risk.RISK_MODELS`, else :class:`ScenarioError`."""
    return str(check_choice("model", model, RISK_MODELS, error=ScenarioError))


def scenario_rng(seed: object) -> np.random.Generator:
    """The generator of a scenario's random draws from a non-negative int seed or a Generator.

    ``None`` is refused: a named scenario is reproducible, so its seed is always explicit.
    """
    if seed is None:
        raise ScenarioError(
            "seed=None: a scenario's map is fixed by its seed; give an int >= 0 or a "
            "numpy.random.Generator."
        )
    return as_generator(seed, "seed", error=ScenarioError)


def make_grid(kind: object, rows: int, cols: int, cell_size: float) -> Grid:
    """A grid of kind ``"square8"``, ``"square4"`` or ``"hex"`` (:data:`GRID_KINDS`)."""
    kind = check_choice("grid", kind, GRID_KINDS, error=ScenarioError)
    if kind == "square8":
        return SquareGrid(rows, cols, connectivity=8, cell_size=cell_size)
    if kind == "square4":
        return SquareGrid(rows, cols, connectivity=4, cell_size=cell_size)
    return HexGrid(rows, cols, cell_size=cell_size)
