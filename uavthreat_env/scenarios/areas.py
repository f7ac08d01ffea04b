"""Threat areas of the §8 maps: ellipses or rectangles painted with uniform random P(S_i)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..grid import Grid
from ..scenario import ScenarioError
from ..validation import check_probability, check_real

__all__ = ["ThreatArea", "paint_areas"]


@dataclass(frozen=True)
class ThreatArea:
    """An elliptic or rectangular area whose cells get P(S_i) uniform in ``[p_low, p_high)`` (§8).

    Attributes
    ----------
    center : (float, float)
        Centre ``(x, y)`` [m], in the frame of :attr:`Grid.centers`.
    radii : (float, float)
        Semi-axes [m] before rotation (along x, along y).
    angle : float
        Rotation of the ellipse [rad], counter-clockwise.
    p_low, p_high : float
        Range of the uniform P(S_i) of the area's cells, ``0 <= p_low <= p_high <= 1``.
    shape : {"ellipse", "rectangle"}
        A rectangle has blunt ends: the tapered tips of a long thin ellipse leave diagonal
        gaps that an 8-connected path slips through between two threat cells.
    """

    center: tuple[float, float]
    radii: tuple[float, float]
    angle: float = 0.0
    p_low: float = 0.0
    p_high: float = 1.0
    shape: str = "ellipse"

    def contains(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each point ``(x, y)`` [m] lies in the ellipse."""
        d = np.asarray(points, dtype=np.float64) - np.asarray(self.center, dtype=np.float64)
        cos, sin = math.cos(self.angle), math.sin(self.angle)
        u = d[:, 0] * cos + d[:, 1] * sin  # coordinates in the ellipse's own axes
        v = -d[:, 0] * sin + d[:, 1] * cos
        a, b = self.radii
        if self.shape == "rectangle":
            return (np.abs(u) <= a) & (np.abs(v) <= b)
        return (u / a) ** 2 + (v / b) ** 2 <= 1.0


def paint_areas(
    grid: Grid, areas: list[ThreatArea] | tuple[ThreatArea, ...], rng: np.random.Generator
) -> NDArray[np.float64]:
    """Flat P(S_i) of ``grid`` from threat areas: uniform random inside each area, zero elsewhere.

    A cell belongs to an area when its centre does. Where areas overlap, the larger value
    holds, so every P(S_i) stays within its areas' ranges; a draw never reaches 1 unless the
    area asks for it (``p_low == p_high == 1``, an impassable wall), so maps of areas with
    ``p_high <= 1`` always leave a path. Draws come from ``rng`` in the order of ``areas``
    and then of the flat cell ids, so a seed fixes the map.
    """
    if not isinstance(grid, Grid):
        raise ScenarioError(f"grid={grid!r} is not a SquareGrid or HexGrid.")
    if not isinstance(rng, np.random.Generator):
        raise ScenarioError(
            f"rng={rng!r} is not a numpy Generator: give np.random.default_rng(seed)."
        )
    if not isinstance(areas, (list, tuple)):
        raise ScenarioError(f"areas={areas!r} is not a list of ThreatArea.")
    p = np.zeros(grid.n_cells)
    below_one = np.nextafter(1.0, 0.0)
    for k, area in enumerate(areas):
        if not isinstance(area, ThreatArea):
            raise ScenarioError(f"areas[{k}]={area!r} is not a ThreatArea.")
        for name in ("center", "radii"):
            pair = getattr(area, name)
            if not (isinstance(pair, (list, tuple, np.ndarray)) and len(pair) == 2):
                raise ScenarioError(f"areas[{k}].{name}={pair!r} is not a pair (x, y) [m].")
            for v in pair:  # a NaN would paint nothing, silently
                check_real(f"areas[{k}].{name}", v, error=ScenarioError)
        check_real(f"areas[{k}].angle", area.angle, error=ScenarioError)
        check_probability(f"areas[{k}].p_low", area.p_low, error=ScenarioError)
        check_probability(f"areas[{k}].p_high", area.p_high, error=ScenarioError)
        if not area.p_low <= area.p_high:
            raise ScenarioError(
                f"areas[{k}] has p_low={area.p_low!r}, p_high={area.p_high!r}: "
                "give 0 <= p_low <= p_high <= 1."
            )
        if area.shape not in ("ellipse", "rectangle"):
            raise ScenarioError(
                f"areas[{k}] has shape={area.shape!r}: use 'ellipse' or 'rectangle'."
            )
        if min(area.radii) <= 0.0:
            raise ScenarioError(f"areas[{k}] has radii={area.radii!r}: give semi-axes > 0 [m].")
        inside = _cells_inside(grid, area)
        if area.p_low == area.p_high:
            draw = np.full(inside.size, float(area.p_low))
        else:
            # uniform(a, b) may round up to b; keep P(S) < 1 so no accidental wall appears.
            draw = np.minimum(rng.uniform(area.p_low, area.p_high, size=inside.size), below_one)
        p[inside] = np.maximum(p[inside], draw)
    return p


_BLOCK = 1 << 16  # cells per block of centres: bounded temporaries on big maps


def _cells_inside(grid: Grid, area: ThreatArea) -> NDArray[np.int64]:
    """Flat ids (increasing) of the cells whose centre lies in ``area``, block by block.

    Without the cached ``grid.centers`` table and its (n, 2) temporaries, so painting a
    2000 x 2000 map costs a few MB beyond the map itself.
    """
    n = grid.n_cells
    found = []
    for start in range(0, n, _BLOCK):
        ids = np.arange(start, min(n, start + _BLOCK), dtype=np.int64)
        found.append(ids[area.contains(grid.center_of(ids))])
    return np.concatenate(found)
