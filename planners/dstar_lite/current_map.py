"""The map a :class:`planners.DStarLite` plans on now: reports, a standing penalty, weights.

A report (``DStarLite.update``) sets P(S) of some cells; a standing penalty
(``DStarLite.set_penalty``, ``update_penalty``: one UAV of a team keeping its §7 penalty on its
own planner) is part of the weights the labels are for, so changing it is an update of the cells
whose penalty changed, like a report. :class:`CurrentMap` checks both, keeps P(S), the plain link
weights (Eq. 6/7, for ``Path.cost``) and the planning weights (plain + penalty), and hands the
planner the cells whose planning weight moved.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_cell_ids, try_asarray

from ..kernels import NO_NRT
from ..path import Path, make_path
from ..weights import MAX_PENALTY, check_penalty, kill_weights, link_weights

__all__ = ["CurrentMap", "penalty_status"]

_Cells = tuple[NDArray[np.int64], NDArray[np.float64]]


@numba.njit(**NO_NRT)
def penalty_status(pen):
    """0: a valid penalty with a positive entry, 1: all zeros, 2: a NaN, negative or too large
    entry (above MAX_PENALTY; one pass over the map, where numpy would make three)."""
    status = 1
    for i in range(pen.shape[0]):
        x = pen[i]
        if not (0.0 <= x <= MAX_PENALTY):
            return 2
        if x > 0.0:
            status = 0
    return status


class CurrentMap:
    """The initial map with every report, its link weights and a standing penalty.

    Parameters
    ----------
    risk : RiskMap
        The initial map (checked).
    c : float
        Per-move constant of Eq. 7 (checked).

    Attributes
    ----------
    w_now : (n_cells,) float64
        The planning weights: link weights (Eq. 6/7) plus the standing penalty.
    p_kill : (n_cells,) float64
        P(S) of every cell, reports applied.
    """

    def __init__(self, risk: RiskMap, c: float) -> None:
        self.grid = risk.grid
        self.c = c
        self._risk0 = risk
        self._risk: RiskMap | None = risk
        self.p_kill = np.array(risk.p_kill, dtype=np.float64)
        self._changed = np.zeros(self.grid.n_cells, dtype=np.bool_)
        self.w_now = np.ascontiguousarray(link_weights(risk, c), dtype=np.float64)
        # A standing penalty: its values and the plain weights (Path.cost), made at its first
        # use; w_now then includes it.
        self._pen: NDArray[np.float64] | None = None
        self._w_base: NDArray[np.float64] | None = None

    @property
    def risk(self) -> RiskMap:
        """The current map (the initial one with every report applied)."""
        if self._risk is None:
            idx = np.flatnonzero(self._changed)
            base = self._risk0
            if base.model is None:
                # A general four-probability map cannot be given a new P(S) cell by cell
                # without choosing which factor changes: take the latent model (P(E) = P(S)).
                base = RiskMap.from_kill_probability(self.grid, base.p_kill, "latent")
            self._risk = base.with_p_kill(idx, self.p_kill[idx])
        return self._risk

    @property
    def weights(self) -> NDArray[np.float64]:
        """The link weights without the standing penalty; read-only view."""
        view = (self.w_now if self._w_base is None else self._w_base).view()
        view.setflags(write=False)
        return view

    @property
    def penalty(self) -> NDArray[np.float64] | None:
        """The standing penalty, None if none was ever set; read-only view."""
        if self._pen is None:
            return None
        view = self._pen.view()
        view.setflags(write=False)
        return view

    def path(self, cells: NDArray[np.int64]) -> Path:
        """The :class:`Path` of ``cells``: ``Path.cost`` on the plain weights, no penalty."""
        w = self.w_now if self._w_base is None else self._w_base
        return make_path(self.grid, cells, w[cells[1:]], self.p_kill[cells])

    def report(self, cells: ArrayLike, p_kill: ArrayLike) -> _Cells:
        """Apply a report (``DStarLite.update``); the cells whose planning weight moved, and
        their new weights."""
        idx, p = self._cell_values(cells, p_kill, "p_kill", 1.0)
        if idx.size == 0:
            return idx, p
        new_w = np.ascontiguousarray(kill_weights(p) + self.c)  # Eq. 6/7, as link_weights
        self.p_kill[idx] = p
        self._changed[idx] = True
        self._risk = None
        if self._w_base is not None:  # a standing penalty: it rides on the new weights
            self._w_base[idx] = new_w
            new_w = new_w + self._pen[idx]
        return self._moved(idx, new_w)

    def update_penalty(self, cells: ArrayLike, penalty: ArrayLike) -> _Cells:
        """Set the standing penalty of some cells (``DStarLite.update_penalty``); as
        :meth:`report`."""
        idx, pen = self._cell_values(cells, penalty, "penalty", math.inf)
        if idx.size == 0:
            return idx, pen
        if self._w_base is None:
            if not pen.any():
                return idx[:0], pen[:0]
            self._start_penalty()
        moved = pen != self._pen[idx]
        idx, pen = idx[moved], pen[moved]
        if idx.size == 0:
            return idx, pen
        self._pen[idx] = pen
        return self._moved(idx, np.ascontiguousarray(self._w_base[idx] + pen))

    def set_penalty(self, penalty: ArrayLike | None) -> _Cells:
        """Set the standing penalty of every cell (``DStarLite.set_penalty``); as
        :meth:`report`."""
        n = self.grid.n_cells
        none = np.zeros(0, dtype=np.int64), np.zeros(0)
        if penalty is None:
            pen = np.zeros(n)
        else:
            pen = np.asarray(penalty)
            if pen.dtype != np.float64 or pen.shape != (n,) or penalty_status(pen) == 2:
                pen = check_penalty(penalty, n)  # converts, or raises naming the problem
        if self._w_base is None:
            if not pen.any():
                return none
            self._start_penalty()
        idx = np.flatnonzero(pen != self._pen)
        if idx.size == 0:
            return none
        self._pen[idx] = pen[idx]
        return self._moved(idx, np.ascontiguousarray(self._w_base[idx] + pen[idx]))

    def _start_penalty(self) -> None:
        self._w_base = self.w_now.copy()  # the plain weights, for Path.cost
        self._pen = np.zeros(self.grid.n_cells)
        self._pen.fill(0.0)  # write its pages now (see state.query_arrays)

    def _moved(self, idx: NDArray[np.int64], new_w: NDArray[np.float64]) -> _Cells:
        """Set the planning weights of ``idx``; the cells among them whose weight moved (an
        unchanged weight needs no repair) and their weights."""
        moved = new_w != self.w_now[idx]
        if not moved.all():
            idx, new_w = idx[moved], new_w[moved]
        self.w_now[idx] = new_w
        return idx, new_w

    def _cell_values(
        self, cells: ArrayLike, values: ArrayLike, name: str, hi: float
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Distinct cells and their values (a repeated cell takes its last value), checked:
        finite, in ``[0, hi]``."""
        idx = check_cell_ids("cells", cells, self.grid.n_cells, ndim=None).reshape(-1)
        what = "probabilities in [0, 1]" if hi == 1.0 else "penalties >= 0"
        raw = try_asarray(values)
        if raw is None or raw.dtype.kind not in "iuf":  # a complex value lost its imaginary part
            raise ValueError(
                f"{name}={values!r} is not real numbers: give {what} (complex, bool, string and "
                "object values are refused)."
            )
        p = raw.astype(np.float64)
        if p.ndim > 0 and p.size != idx.size:
            raise ValueError(
                f"{name} has {p.size} values for {idx.size} cells: give one {'P(S)' if hi == 1.0 else 'penalty'} per cell or a scalar."
            )
        p = np.broadcast_to(p.reshape(-1) if p.ndim else p, idx.shape).copy()
        bad = ~np.isfinite(p) | (p < 0.0) | (p > hi)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            kind = "kill probabilities must be finite and in [0, 1]" if hi == 1.0 else (
                "penalties must be finite and >= 0"
            )  # fmt: skip
            raise ValueError(f"{name} for cell {int(idx[k])} is {float(p[k])!r}: {kind}.")
        if idx.size > 1:
            _, last = np.unique(idx[::-1], return_index=True)
            keep = idx.size - 1 - last
            idx, p = idx[keep], p[keep]
        return idx, p
