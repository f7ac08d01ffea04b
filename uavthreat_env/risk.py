"""The threat probability map (paper §3): Eq. 1 (occupancy posterior) and Eq. 2 (kill probability).

A :class:`RiskMap` holds, per cell ``i``:

* ``p_occupied``      p_i = P(E_i | X_1..X_k), the probability that an adversary is in the cell;
* ``p_detect_given_threat``  P(D_i | E_i);
* ``p_detect_given_clear``   P(D_i | ~E_i) (false detections);
* ``p_kill_given_detect``    P(S_i | D_i).

From these, Eq. 2 gives the marginal kill probability of one entry,
``P(S_i) = P(S|D) * (P(D|E) p_i + P(D|~E) (1 - p_i))``. Given the latent presence E_i, each
entry into the cell is detected and neutralised independently, with probability
``p_kill_if_threat = P(S|D) P(D|E)`` or ``p_kill_if_clear = P(S|D) P(D|~E)``; the presence is
drawn once per episode and shared by every UAV, which correlates UAVs that share cells (§7).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .grid import Grid
from .validation import (
    check_cell_ids,
    check_choice,
    check_probabilities,
    check_reals,
    try_asarray,
)

__all__ = [
    "RiskMap",
    "RiskMapError",
    "occupancy_posterior",
    "RISK_MODELS",
    "exposure",
    "survival_probability",
    "as_cell_probabilities",
    "check_risk_map",
    "kill_probability",
]

RISK_MODELS = ("latent", "independent")


class RiskMapError(ValueError):
    """A probability map argument that is not a valid probability per cell."""


def _first_bad(grid: Grid | None, mask: NDArray[np.bool_]) -> str:
    flat = int(np.flatnonzero(mask.reshape(-1))[0])
    if grid is not None and mask.size == grid.n_cells:
        r, c = divmod(flat, grid.cols)
        return f"cell {flat} (row {r}, col {c})"
    return f"entry {flat}"


def _real_array(name: str, value: object) -> NDArray[np.float64]:
    """``value`` as a float64 array; complex, bool and text values are refused.

    A complex probability would otherwise lose its imaginary part with only a warning, and
    ``"0.5"`` would be parsed as a number.
    """

    def not_numeric() -> RiskMapError:  # built on failure only: repr of a big map is slow
        return RiskMapError(f"{name}={value!r} is not numeric: give probabilities in [0, 1].")

    raw = try_asarray(value)
    if raw is None or raw.dtype.kind in "SUV":
        raise not_numeric()
    if raw.dtype.kind == "O":
        try:  # e.g. a list mixing numbers and None: let float64 decide (None becomes NaN)
            return np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise not_numeric() from None
    return check_reals(name, value, what="real probabilities in [0, 1]", error=RiskMapError)


def as_cell_probabilities(name: str, value: ArrayLike, grid: Grid) -> NDArray[np.float64]:
    """Validate a scalar, flat ``(n_cells,)`` or ``(rows, cols)`` probability array; return it flat.

    Raises :class:`RiskMapError` naming ``name``, the first bad cell and its value.
    """
    if not isinstance(grid, Grid):
        raise RiskMapError(f"grid={grid!r} is not a SquareGrid or HexGrid.")
    arr = _real_array(name, value)
    if arr.ndim == 0:
        arr = np.full(grid.n_cells, float(arr))
    elif arr.shape == (grid.rows, grid.cols):
        arr = arr.reshape(-1).copy()
    elif arr.shape == (grid.n_cells,):
        arr = arr.copy()
    else:
        raise RiskMapError(
            f"{name} has shape {arr.shape}: give a scalar, ({grid.n_cells},) flat or "
            f"({grid.rows}, {grid.cols}) per-cell values for this grid."
        )
    bad = ~np.isfinite(arr) | (arr < 0.0) | (arr > 1.0)
    if bad.any():
        where = _first_bad(grid, bad)
        v = float(arr.reshape(-1)[np.flatnonzero(bad)[0]])
        raise RiskMapError(
            f"{name} at {where} is {v!r}: probabilities must be finite and in [0, 1]."
        )
    arr.setflags(write=False)
    return arr


def occupancy_posterior(readings: ArrayLike, prior: ArrayLike) -> NDArray[np.float64]:
    """Fuse sensor readings into the occupancy probability P(E_i | X_1..X_k) by Eq. 1.

    Parameters
    ----------
    readings : array_like, shape ``(k, ...)``
        ``readings[j]`` is P(E_i | X_j), the occupancy probability that reading ``j`` alone
        gives each cell (any cell shape after the first axis). A sensor that does not see a
        cell reports the prior there, which Eq. 1 leaves uninformative. ``k = 0`` gives the prior.
    prior : array_like
        P(E_i), broadcastable to the cell shape; must lie strictly in (0, 1).

    Returns
    -------
    ndarray of float64, the cell shape of ``readings[0]`` (or of ``prior`` when ``k = 0``).

    Notes
    -----
    Eq. 1 is computed in log-odds form, ``logit(p) = sum_j logit(r_j) - (k - 1) logit(prior)``,
    which is exact and does not overflow. A reading of exactly 1 (or 0) is handled exactly:
    it is a certain observation, and the posterior is 1 (or 0). A cell with both a reading of
    0 and a reading of 1 is contradictory and raises :class:`RiskMapError`.

    Examples
    --------
    >>> occupancy_posterior([[0.8, 0.5], [0.8, 0.2]], prior=0.5).round(3).tolist()
    [0.941, 0.2]
    """
    r = _real_array("readings", readings)
    pr = _real_array("prior", prior)
    if r.ndim == 0:
        raise RiskMapError(
            "readings is a scalar: give an array of shape (k, ...) with one row per reading."
        )
    bad = ~np.isfinite(pr) | (pr <= 0.0) | (pr >= 1.0)
    if bad.any():
        v = float(pr.reshape(-1)[np.flatnonzero(bad.reshape(-1))[0]])
        raise RiskMapError(f"prior has value {v!r}: P(E) must lie strictly in (0, 1) for Eq. 1.")
    badr = ~np.isfinite(r) | (r < 0.0) | (r > 1.0)
    if badr.any():
        idx = np.unravel_index(int(np.flatnonzero(badr.reshape(-1))[0]), r.shape)
        raise RiskMapError(
            f"readings{[int(i) for i in idx]} is {float(r[idx])!r}: readings must be probabilities in [0, 1]."
        )
    k = r.shape[0]
    try:
        cell_shape = np.broadcast_shapes(r.shape[1:], pr.shape)
        if (k > 0 or r.ndim > 1) and cell_shape != r.shape[1:]:
            raise ValueError  # the prior would stretch the readings' cells, not fit them
    except ValueError:
        raise RiskMapError(
            f"prior has shape {pr.shape} and readings {r.shape}: give a prior broadcastable to "
            f"the cell shape {r.shape[1:]} of the readings."
        ) from None
    if k == 0:
        return np.broadcast_to(pr, cell_shape).astype(np.float64)
    ones = (r == 1.0).any(axis=0)
    zeros = (r == 0.0).any(axis=0)
    clash = ones & zeros
    if np.any(clash):
        idx = np.unravel_index(
            int(np.flatnonzero(np.broadcast_to(clash, cell_shape))[0]), cell_shape
        )
        raise RiskMapError(
            f"readings contradict each other at cell {[int(i) for i in idx]}: one reading is 0 and another 1. "
            "Drop one of them or give readings strictly inside (0, 1)."
        )
    with np.errstate(divide="ignore"):
        logit_r = np.log(r) - np.log1p(-r)
    logit_prior = np.log(pr) - np.log1p(-pr)
    finite = np.where(np.isfinite(logit_r), logit_r, 0.0)
    total = finite.sum(axis=0) - (k - 1) * logit_prior
    post = np.empty(cell_shape)
    # stable sigmoid
    total = np.broadcast_to(total, cell_shape)
    pos = total >= 0
    post[pos] = 1.0 / (1.0 + np.exp(-total[pos]))
    e = np.exp(total[~pos])
    post[~pos] = e / (1.0 + e)
    post = np.where(np.broadcast_to(ones, cell_shape), 1.0, post)
    post = np.where(np.broadcast_to(zeros, cell_shape), 0.0, post)
    return post


@dataclass(frozen=True, eq=False)
class RiskMap:
    """Per-cell threat probabilities of a grid and the kill probability P(S_i) of Eq. 2.

    Every probability argument is a scalar, a flat ``(n_cells,)`` array or a ``(rows, cols)``
    array; it is stored flat and read-only. NaN, values outside [0, 1] or a wrong shape raise
    :class:`RiskMapError` naming the argument and the first bad cell.

    Examples
    --------
    >>> from uavthreat_env.grid import SquareGrid
    >>> risk = RiskMap(SquareGrid(1, 2), p_occupied=[0.5, 0.0], p_detect_given_threat=0.8,
    ...                p_detect_given_clear=0.1, p_kill_given_detect=0.5)
    >>> risk.p_kill.tolist()   # 0.5 * (0.8 * 0.5 + 0.1 * 0.5), 0.5 * 0.1
    [0.225, 0.05]
    """

    grid: Grid
    p_occupied: NDArray[np.float64]
    p_detect_given_threat: NDArray[np.float64]
    p_detect_given_clear: NDArray[np.float64]
    p_kill_given_detect: NDArray[np.float64]

    def __post_init__(self) -> None:
        if not isinstance(self.grid, Grid):
            raise RiskMapError(f"grid={self.grid!r} is not a SquareGrid or HexGrid.")
        for name in (
            "p_occupied",
            "p_detect_given_threat",
            "p_detect_given_clear",
            "p_kill_given_detect",
        ):
            object.__setattr__(
                self, name, as_cell_probabilities(name, getattr(self, name), self.grid)
            )

    @classmethod
    def from_kill_probability(cls, grid: Grid, p_kill: ArrayLike, model: str = "latent") -> RiskMap:
        """A map whose Eq. 2 kill probability is ``p_kill``, under a risk model.

        ``"latent"``: an adversary sits in cell i with probability P(S_i) and neutralises
        every UAV that enters the cell (one adversary, shared by all UAVs: the §7 model).
        ``"independent"``: every entry into cell i neutralises independently with
        probability P(S_i) (an adversary is always present and detects with P(S_i)).
        """
        p = as_cell_probabilities("p_kill", p_kill, grid)
        model = check_choice("model", model, RISK_MODELS, error=RiskMapError)
        if model == "latent":
            return cls(grid, p, 1.0, 0.0, 1.0)
        return cls(grid, 1.0, p, 0.0, 1.0)

    @cached_property
    def p_kill_if_threat(self) -> NDArray[np.float64]:
        """Kill probability of one entry when the adversary is present: P(S|D) P(D|E)."""
        out = self.p_kill_given_detect * self.p_detect_given_threat
        out.setflags(write=False)
        return out

    @cached_property
    def p_kill_if_clear(self) -> NDArray[np.float64]:
        """Kill probability of one entry when no adversary is present: P(S|D) P(D|~E)."""
        out = self.p_kill_given_detect * self.p_detect_given_clear
        out.setflags(write=False)
        return out

    @cached_property
    def p_kill(self) -> NDArray[np.float64]:
        """P(S_i) of Eq. 2, flat ``(n_cells,)``."""
        out = np.clip(
            kill_probability(
                self.p_occupied,
                self.p_detect_given_threat,
                self.p_detect_given_clear,
                self.p_kill_given_detect,
            ),
            0.0,
            1.0,
        )
        out.setflags(write=False)
        return out

    @cached_property
    def exposure(self) -> NDArray[np.float64]:
        """``-log(1 - P(S_i))`` per cell (Eq. 6 weight, ``inf`` where P(S) = 1), computed once."""
        out = exposure(self.p_kill)
        out.setflags(write=False)
        return out

    @property
    def model(self) -> str | None:
        """``"latent"`` or ``"independent"`` when the map has that form, else ``None``."""
        if np.all(self.p_kill_given_detect == 1.0) and np.all(self.p_detect_given_clear == 0.0):
            if np.all(self.p_detect_given_threat == 1.0):
                return "latent"
            if np.all(self.p_occupied == 1.0):
                return "independent"
        return None

    @property
    def impassable(self) -> NDArray[np.bool_]:
        """Cells with P(S) = 1: no UAV survives an entry, so planners never route through them."""
        return self.p_kill >= 1.0

    def survival(self, cells: ArrayLike) -> float:
        """Eq. 3: probability that one UAV entering every cell of ``cells`` survives.

        A cell entered once counts ``1 - P(S_i)``. A cell entered ``m > 1`` times (a walk that
        loops back, e.g. to turn) counts once, exactly: its presence is drawn once, so it
        survives with ``p_i (1 - a_i)^m + (1 - p_i) (1 - b_i)^m`` (``a``, ``b`` the kill
        probabilities of an entry with and without the adversary), not ``(1 - P(S_i))^m``;
        on a latent map a second entry adds no risk, on an independent map it does.
        """
        idx = check_cell_ids(
            "cells", cells, self.grid.n_cells, ndim=None, error=RiskMapError
        ).reshape(-1)
        unique, counts = np.unique(idx, return_counts=True)
        if unique.size == idx.size:  # each entered once: Eq. 3 as it stands, in path order
            return survival_probability(self.p_kill[idx])
        once, again, m = unique[counts == 1], unique[counts > 1], counts[counts > 1]
        p = self.p_occupied[again]
        loops = (
            p * (1.0 - self.p_kill_if_threat[again]) ** m
            + (1.0 - p) * (1.0 - self.p_kill_if_clear[again]) ** m
        )
        with np.errstate(divide="ignore"):  # a sure kill gives survival 0
            return float(np.exp(np.sum(np.log1p(-self.p_kill[once])) + np.sum(np.log(loops))))

    def replace(self, **changes: ArrayLike) -> RiskMap:
        """A copy with some of the four probability arrays replaced (validated again)."""
        fields = {
            "p_occupied": self.p_occupied,
            "p_detect_given_threat": self.p_detect_given_threat,
            "p_detect_given_clear": self.p_detect_given_clear,
            "p_kill_given_detect": self.p_kill_given_detect,
        }
        unknown = set(changes) - set(fields)
        if unknown:
            raise RiskMapError(
                f"replace() got unknown fields {sorted(unknown)}: use {sorted(fields)}."
            )
        fields.update(changes)
        return RiskMap(self.grid, **fields)

    def with_p_kill(self, cells: ArrayLike, p_kill: ArrayLike) -> RiskMap:
        """A copy in which the given cells have kill probability ``p_kill`` (latent or independent maps).

        The change keeps the map's model: for ``latent`` maps it sets P(E), for ``independent``
        maps P(D|E).
        """
        model = self.model
        if model is None:
            raise RiskMapError(
                "with_p_kill needs a 'latent' or 'independent' map: use replace() to set the "
                "four probabilities of a general map."
            )
        idx = check_cell_ids(
            "cells", cells, self.grid.n_cells, ndim=None, error=RiskMapError
        ).reshape(-1)
        values = check_probabilities("p_kill", p_kill, error=RiskMapError)
        try:
            values = np.broadcast_to(values, idx.shape)
        except ValueError:
            raise RiskMapError(
                f"p_kill has shape {values.shape}: give one value or one per cell of cells "
                f"({idx.size})."
            ) from None
        new = np.array(self.p_kill, dtype=np.float64)
        new[idx] = values
        return RiskMap.from_kill_probability(self.grid, new, model)

    def __repr__(self) -> str:
        return (
            f"RiskMap(grid={self.grid!r}, model={self.model!r}, max P(S)={float(self.p_kill.max()):.3g}, "
            f"mean P(S)={float(self.p_kill.mean()):.3g})"
        )

    def equals(self, other: RiskMap) -> bool:
        return (
            isinstance(other, RiskMap)
            and self.grid == other.grid
            and all(
                np.array_equal(getattr(self, n), getattr(other, n))
                for n in (
                    "p_occupied",
                    "p_detect_given_threat",
                    "p_detect_given_clear",
                    "p_kill_given_detect",
                )
            )
        )


def check_risk_map(
    risk: object, name: str = "risk", error: type[ValueError] = RiskMapError
) -> RiskMap:
    """Return ``risk`` if it is a :class:`RiskMap`, else raise ``error`` naming ``name``.

    The one check of a risk-map argument, for every layer (evaluation, planners, ...).
    """
    if not isinstance(risk, RiskMap):
        raise error(
            f"{name}={risk!r} is not a RiskMap: build one with RiskMap(...) or "
            "RiskMap.from_kill_probability(grid, p_kill, model)."
        )
    return risk


def kill_probability(p_occupied, p_detect_given_threat, p_detect_given_clear, p_kill_given_detect):
    """Eq. 2, ``P(S) = P(S|D) (P(D|E) p + P(D|~E) (1 - p))``: the kill probability of one entry.

    The one implementation of Eq. 2: works elementwise on floats and numpy arrays, and is
    compiled inline into the simulator's numba kernels (:mod:`uavthreat_env.kernels`). No
    clipping (callers clip where rounding could leave [0, 1]).
    """
    return p_kill_given_detect * (
        p_detect_given_threat * p_occupied + p_detect_given_clear * (1.0 - p_occupied)
    )


def survival_probability(p_kill_of_cells: ArrayLike) -> float:
    """Eq. 3: ``prod (1 - P(S_i))`` over the given per-entry kill probabilities (0 if any is 1)."""
    p = check_probabilities("p_kill_of_cells", p_kill_of_cells, error=RiskMapError)
    with np.errstate(divide="ignore"):  # a cell with P(S) = 1 gives survival 0
        return float(np.exp(np.sum(np.log1p(-p)))) if p.size else 1.0


def exposure(p_kill: ArrayLike) -> NDArray[np.float64]:
    """``-log(1 - P(S))`` per cell: a cell's exposure (Eq. 3 in log form) and its Eq. 6 link weight.

    ``inf`` where P(S) = 1; exactly 0 where P(S) = 0.
    """
    p = check_probabilities("p_kill", p_kill, error=RiskMapError)
    with np.errstate(divide="ignore"):
        w = -np.log1p(-p)
    return np.where(w < 0.0, 0.0, w)  # -log1p(-0) is -0.0
