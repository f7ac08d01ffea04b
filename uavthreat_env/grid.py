"""Cell grids of the mission region (paper §4, Figure 6.1).

Cells are numbered by a flat id ``cell = row * cols + col``. Centres are in metres in an
(x, y) frame where x grows with the column and y grows with the row. Directions of motion
are numbered counter-clockwise by angle in that frame, starting east, so that direction
``k`` of a grid with ``D`` directions has heading ``k * 360° / D``; the heading-aware
planner and the turn-limited kinematics rely on that order.

The neighbour of a cell in direction ``k`` is found from a small offsets table
``offsets[row % 2, k] = (d_row, d_col)`` (the two parities differ only on hex grids), so
compiled kernels work on the implicit grid without a materialised neighbour table.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .validation import check_cell_ids, check_int, check_int_pair, check_real, is_int

__all__ = ["Grid", "SquareGrid", "HexGrid", "GridError", "MAX_CELLS"]

# Largest grid: 10**8 cells (10000 x 10000), whose per-cell arrays already take 800 MB each.
# Larger requests (rows=10**9, ...) are refused before anything is allocated per cell.
MAX_CELLS = 10**8


class GridError(ValueError):
    """A cell, coordinate or grid parameter that does not fit the grid."""


def _check_positive_int(name: str, value: object) -> int:
    if not is_int(value) or int(value) < 1:  # type: ignore[arg-type]
        raise GridError(f"{name}={value!r} is not a positive integer: give a whole number >= 1.")
    return int(value)


#: Largest cell side [m] accepted: 10^9 m, far beyond any mission region.
MAX_CELL_SIZE = 1e9
#: Smallest cell side [m] accepted: a micrometre, far below any mission's cells; smaller sides
#: (down to subnormal numbers) leave the refinement's geometry (§6) nothing to resolve.
MIN_CELL_SIZE = 1e-6


def _check_cell_size(value: object) -> float:
    size = check_real(
        "cell_size", value, finite=False, hint="give a length in metres > 0", error=GridError
    )
    if not math.isfinite(size) or size <= 0.0:
        raise GridError(f"cell_size={value!r} must be a finite length in metres > 0.")
    if size < MIN_CELL_SIZE:
        raise GridError(
            f"cell_size={value!r} is below {MIN_CELL_SIZE:g} m: give a cell size in metres "
            "(a region's cells are metres to kilometres across)."
        )
    if size > MAX_CELL_SIZE:
        # coordinates of a large grid would overflow to inf (and area generators with them)
        raise GridError(
            f"cell_size={value!r} exceeds {MAX_CELL_SIZE:g} m: give a cell size in metres "
            "(a region's cells are metres to kilometres across)."
        )
    return size


class Grid:
    """Common interface of :class:`SquareGrid` and :class:`HexGrid`.

    Attributes
    ----------
    rows, cols : int
        Grid shape; ``n_cells = rows * cols``.
    cell_size : float
        Square grids: side of a cell [m]. Hex grids: distance between the centres of two
        adjacent cells [m].
    kind : str
        ``"square"`` or ``"hex"``.
    """

    kind: str = ""

    def __init__(self, rows: int, cols: int, cell_size: float = 1.0) -> None:
        self.rows = _check_positive_int("rows", rows)
        self.cols = _check_positive_int("cols", cols)
        self.cell_size = _check_cell_size(cell_size)
        if self.rows * self.cols < 2:
            raise GridError(
                f"a {self.rows}x{self.cols} grid has a single cell: a mission needs at least 2 cells."
            )
        if self.rows * self.cols > MAX_CELLS:
            raise GridError(
                f"rows={self.rows}, cols={self.cols} make {self.rows * self.cols} cells, above "
                f"MAX_CELLS={MAX_CELLS}: give a grid of at most {MAX_CELLS} cells."
            )

    # ----------------------------------------------------------------- shape and ids
    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def max_degree(self) -> int:
        """Number of directions of motion (the width of :attr:`neighbors`)."""
        return int(self.offsets.shape[1])

    def contains(self, row: int, col: int) -> bool:
        return 0 <= row < self.rows and 0 <= col < self.cols

    def index(self, row: int, col: int) -> int:
        """Flat id of cell ``(row, col)``; :class:`GridError` outside the grid."""
        r, c = self._check_row_col("cell", (row, col))
        return r * self.cols + c

    def row_col(self, cell: int) -> tuple[int, int]:
        """``(row, col)`` of a flat cell id; :class:`GridError` outside the grid."""
        cell = self.check_cell("cell", cell)
        return divmod(cell, self.cols)

    def check_cell(self, name: str, cell: object) -> int:
        """Validate a flat cell id given as argument ``name``; return it as ``int``."""
        if not is_int(cell):
            raise GridError(
                f"{name}={cell!r} is not a flat cell id: give an int in [0, {self.n_cells})."
            )
        if not 0 <= int(cell) < self.n_cells:
            raise GridError(
                f"{name}={int(cell)} is outside the {self.rows}x{self.cols} grid: "
                f"flat ids run from 0 to {self.n_cells - 1}."
            )
        return int(cell)

    def _check_row_col(self, name: str, rc: object) -> tuple[int, int]:
        row, col = check_int_pair(name, rc, "a (row, col) pair of ints", error=GridError)
        if not self.contains(row, col):
            raise GridError(
                f"{name}=({row}, {col}) is outside the {self.rows}x{self.cols} grid: "
                f"rows run 0..{self.rows - 1} and cols 0..{self.cols - 1} (0-based)."
            )
        return row, col

    def cell_of(self, name: str, where: object) -> int:
        """Flat id of ``where``, given as ``(row, col)`` or as a flat id; argument ``name`` in errors."""
        if is_int(where):
            return self.check_cell(name, where)
        r, c = self._check_row_col(name, where)
        return r * self.cols + c

    def endpoints(
        self, origin: object, target: object, *, error: type[ValueError] = GridError
    ) -> tuple[int, int]:
        """Flat ids of a mission's ``origin`` and ``target`` (each ``(row, col)`` or a flat id).

        The one check of a pair of mission endpoints (scenarios, planners): both on the grid
        (:class:`GridError` otherwise) and different (``error`` otherwise).
        """
        o = self.cell_of("origin", origin)
        t = self.cell_of("target", target)
        if o == t:
            raise error(
                f"origin and target are the same cell {self.row_col(o)}: give two different cells."
            )
        return o, t

    # ------------------------------------------------------------------ geometry
    @property
    def offsets(self) -> NDArray[np.int64]:
        """``(2, max_degree, 2)`` table of ``(d_row, d_col)`` by row parity and direction."""
        raise NotImplementedError

    @property
    def direction_angles(self) -> NDArray[np.float64]:
        """Heading of each direction [rad], counter-clockwise from east."""
        d = self.max_degree
        return np.arange(d, dtype=np.float64) * (2.0 * np.pi / d)

    @property
    def step_lengths(self) -> NDArray[np.float64]:
        """Length of a move in each direction [m], shape ``(max_degree,)``."""
        raise NotImplementedError

    @cached_property
    def centers(self) -> NDArray[np.float64]:
        """Cell centres [m], shape ``(n_cells, 2)`` of ``(x, y)``."""
        r, c = np.divmod(np.arange(self.n_cells), self.cols)
        return np.stack(self._center_xy(r, c), axis=1)

    def _center_xy(self, r: NDArray, c: NDArray) -> tuple[NDArray, NDArray]:
        raise NotImplementedError

    @cached_property
    def neighbors(self) -> NDArray[np.int64]:
        """Neighbour table, shape ``(n_cells, max_degree)``; ``-1`` where a move leaves the grid.

        Column ``k`` is the neighbour in direction ``k`` (see :attr:`direction_angles`).
        """
        # built row parity by row parity and direction by direction, so the temporaries are
        # a few (rows/2, cols) blocks rather than several (n, D) tables
        rows, cols = self.rows, self.cols
        table = np.empty((rows, cols, self.max_degree), dtype=np.int64)
        c = np.arange(cols, dtype=np.int64)[None, :]
        for parity in (0, 1):
            r = np.arange(parity, rows, 2, dtype=np.int64)[:, None]
            for k, (dr, dc) in enumerate(self.offsets[parity].tolist()):
                nr, nc = r + dr, c + dc
                inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
                table[parity::2, :, k] = np.where(inside, nr * cols + nc, -1)
        table = table.reshape(self.n_cells, self.max_degree)
        table.setflags(write=False)
        return table

    def neighbor(self, cell: int, direction: int) -> int:
        """Neighbour of ``cell`` in ``direction``, or ``-1`` off the grid."""
        r, c = divmod(self.check_cell("cell", cell), self.cols)
        direction = check_int(
            "direction",
            direction,
            lo=0,
            hi=self.max_degree - 1,
            hint=f"give a direction in [0, {self.max_degree}) of this grid",
            error=GridError,
        )
        dr, dc = self.offsets[r % 2, direction]
        nr, nc = r + int(dr), c + int(dc)
        return nr * self.cols + nc if self.contains(nr, nc) else -1

    def direction_between(self, a: int, b: int) -> int:
        """Direction ``k`` with ``neighbors[a, k] == b``; :class:`GridError` if not adjacent."""
        row = self.neighbors[self.check_cell("a", a)]
        hit = np.flatnonzero(row == self.check_cell("b", b))
        if hit.size == 0:
            raise GridError(f"cells {a} and {b} are not adjacent on this grid.")
        return int(hit[0])

    def center_of(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Centres [m] of the given flat cells, shape ``(k, 2)``, without building :attr:`centers`."""
        idx = check_cell_ids("cells", cells, self.n_cells, ndim=None, error=GridError).reshape(-1)
        r, c = np.divmod(idx, self.cols)
        return np.stack(self._center_xy(r, c), axis=1).astype(np.float64)

    def adjacent(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
        """Elementwise: is cell ``b`` a neighbour of cell ``a``? (no neighbour table needed)."""
        a = check_cell_ids("a", a, self.n_cells, ndim=None, error=GridError)
        b = check_cell_ids("b", b, self.n_cells, ndim=None, error=GridError)
        if a.shape != b.shape:
            try:
                a, b = np.broadcast_arrays(a, b)
            except ValueError:
                raise GridError(
                    f"a has shape {a.shape} and b {b.shape}: give cell ids of broadcastable shapes."
                ) from None
        ra, ca = np.divmod(a, self.cols)
        rb, cb = np.divmod(b, self.cols)
        off = self.offsets[ra % 2]  # (..., D, 2)
        return ((off[..., 0] == (rb - ra)[..., None]) & (off[..., 1] == (cb - ca)[..., None])).any(
            axis=-1
        )

    def distance(self, a: int, b: int) -> float:
        """Euclidean distance between the centres of cells ``a`` and ``b`` [m]."""
        pa, pb = self.centers[self.check_cell("a", a)], self.centers[self.check_cell("b", b)]
        return float(np.hypot(*(pa - pb)))

    def locate(self, points: ArrayLike) -> NDArray[np.int64]:
        """Flat id of the cell containing each point ``(x, y)`` [m]; ``-1`` outside the region."""
        raise NotImplementedError

    @staticmethod
    def _points(points: ArrayLike) -> NDArray[np.float64]:
        """``points`` as a ``(k, 2)`` float64 array; non-finite points are moved outside the region."""
        try:
            raw = np.asarray(points)
        except (TypeError, ValueError):
            raw = np.asarray(None)
        if raw.size == 0 and raw.ndim >= 1:
            return np.zeros((0, 2), dtype=np.float64)
        if raw.dtype.kind not in "iuf" or raw.ndim == 0 or raw.shape[-1] != 2:
            raise GridError(
                f"points has shape {raw.shape} and dtype {raw.dtype}: give real (x, y) "
                "coordinates [m], shape (2,) or (k, 2)."
            )
        p = raw.astype(np.float64).reshape(-1, 2)
        return np.where(np.isfinite(p).all(axis=1)[:, None], p, -1.0)  # (-1, -1) is off the grid

    def cell_polygon(self, cell: int) -> NDArray[np.float64]:
        """Vertices of the cell's boundary [m], shape ``(k, 2)``, counter-clockwise."""
        raise NotImplementedError

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the region [m]."""
        raise NotImplementedError

    def as_image(self, values: ArrayLike) -> NDArray:
        """Reshape a flat per-cell array to ``(rows, cols)`` (hex grids in their offset layout)."""
        try:
            arr = np.asarray(values)
        except (TypeError, ValueError):  # ragged nested lists
            arr = np.asarray(None)
        if arr.shape[:1] != (self.n_cells,):
            raise GridError(
                f"values has shape {arr.shape}: expected ({self.n_cells}, ...) per-cell values."
            )
        return arr.reshape((self.rows, self.cols) + arr.shape[1:])

    def spec(self) -> dict:
        """A JSON-ready description, inverse of :func:`grid_from_spec`."""
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Grid) and self.spec() == other.spec()

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.spec().items())))

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.spec().items() if k != "kind")
        return f"{type(self).__name__}({args})"


class SquareGrid(Grid):
    """Square cells; 4-connected (edges) or 8-connected (edges and the oblique moves of §8).

    Cell ``(row, col)`` spans ``[col, col + 1) x [row, row + 1)`` times ``cell_size``.

    Examples
    --------
    >>> g = SquareGrid(3, 3)
    >>> g.index(1, 2), g.row_col(5), g.neighbors[4].tolist()
    (5, (1, 2), [5, 8, 7, 6, 3, 0, 1, 2])
    """

    kind = "square"

    def __init__(self, rows: int, cols: int, connectivity: int = 8, cell_size: float = 1.0) -> None:
        super().__init__(rows, cols, cell_size)
        if not is_int(connectivity) or connectivity not in (4, 8):
            raise GridError(f"connectivity={connectivity!r} is not supported: use 4 or 8.")
        self.connectivity = int(connectivity)

    @cached_property
    def offsets(self) -> NDArray[np.int64]:  # type: ignore[override]
        if self.connectivity == 8:
            d = [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)]
        else:
            d = [(0, 1), (1, 0), (0, -1), (-1, 0)]
        table = np.array([d, d], dtype=np.int64)
        table.setflags(write=False)
        return table

    @property
    def step_lengths(self) -> NDArray[np.float64]:
        off = self.offsets[0]
        return np.hypot(off[:, 0], off[:, 1]).astype(np.float64) * self.cell_size

    def _center_xy(self, r, c):
        return (c + 0.5) * self.cell_size, (r + 0.5) * self.cell_size

    def locate(self, points: ArrayLike) -> NDArray[np.int64]:
        p = self._points(points)
        c = np.floor(p[:, 0] / self.cell_size)
        r = np.floor(p[:, 1] / self.cell_size)
        inside = (r >= 0) & (r < self.rows) & (c >= 0) & (c < self.cols)
        return np.where(inside, r * self.cols + c, -1).astype(np.int64)

    def cell_polygon(self, cell: int) -> NDArray[np.float64]:
        r, c = self.row_col(cell)
        s = self.cell_size
        x0, y0 = c * s, r * s
        return np.array([[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        return (0.0, self.cols * self.cell_size, 0.0, self.rows * self.cell_size)

    def spec(self) -> dict:
        return {
            "kind": "square",
            "rows": self.rows,
            "cols": self.cols,
            "connectivity": self.connectivity,
            "cell_size": self.cell_size,
        }


_SQRT3 = math.sqrt(3.0)


class HexGrid(Grid):
    """Pointy-top hexagonal cells in the "odd-r" offset layout (Figure 6.1).

    Row ``r`` of hexagons sits at ``y = r * cell_size * sqrt(3)/2``; odd rows are shifted
    half a cell to the east. ``cell_size`` is the distance between adjacent centres, so
    every move is ``cell_size`` long and the six directions are 60° apart (0° east, 60°
    north-east, ...). The hexagon's circumradius is ``cell_size / sqrt(3)``.

    Examples
    --------
    >>> g = HexGrid(3, 3)
    >>> g.neighbors[g.index(1, 1)].tolist()   # odd row: the upper and lower rows lean east
    [5, 8, 7, 3, 1, 2]
    """

    kind = "hex"

    @cached_property
    def offsets(self) -> NDArray[np.int64]:  # type: ignore[override]
        even = [(0, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0)]
        odd = [(0, 1), (1, 1), (1, 0), (0, -1), (-1, 0), (-1, 1)]
        table = np.array([even, odd], dtype=np.int64)
        table.setflags(write=False)
        return table

    @property
    def step_lengths(self) -> NDArray[np.float64]:
        return np.full(6, self.cell_size)

    @property
    def circumradius(self) -> float:
        return self.cell_size / _SQRT3

    def _center_xy(self, r, c):
        s = self.cell_size
        return s * (c + 0.5 + 0.5 * (r % 2)), s * (_SQRT3 / 2.0) * r + self.circumradius

    def locate(self, points: ArrayLike) -> NDArray[np.int64]:
        # The hexagons are the Voronoi cells of their centres: take the nearest centre among
        # the candidates of the two nearest rows, then reject points outside the outer hexagons.
        p = self._points(points)
        s = self.cell_size
        row_f = (p[:, 1] - self.circumradius) / (s * _SQRT3 / 2.0)
        best = np.full(len(p), -1, dtype=np.int64)
        best_d = np.full(len(p), np.inf)
        base = np.floor(row_f).astype(np.int64)
        for dr in (0, 1):
            r = base + dr
            for dc in (-1, 0, 1):
                c = np.floor(p[:, 0] / s - 0.5 * (r % 2)).astype(np.int64) + dc
                ok = (r >= 0) & (r < self.rows) & (c >= 0) & (c < self.cols)
                cx, cy = self._center_xy(r, c)
                d = np.hypot(p[:, 0] - cx, p[:, 1] - cy)
                better = ok & (d < best_d)
                best = np.where(better, r * self.cols + c, best)
                best_d = np.where(better, d, best_d)
        # A point nearest to a boundary cell's centre may still lie outside its hexagon.
        found = best >= 0
        if found.any():
            ctr = self.centers[best[found]]
            inside = _inside_pointy_hex(p[found] - ctr, self.circumradius)
            idx = np.flatnonzero(found)
            best[idx[~inside]] = -1
        return best

    def cell_polygon(self, cell: int) -> NDArray[np.float64]:
        cx, cy = self.centers[self.check_cell("cell", cell)]
        ang = np.deg2rad(30.0 + 60.0 * np.arange(6))
        return np.stack(
            [cx + self.circumradius * np.cos(ang), cy + self.circumradius * np.sin(ang)], 1
        )

    @property
    def extent(self) -> tuple[float, float, float, float]:
        s, rad = self.cell_size, self.circumradius
        xmax = s * (self.cols + (0.5 if self.rows > 1 else 0.0))
        ymax = s * (_SQRT3 / 2.0) * (self.rows - 1) + 2.0 * rad
        return (0.0, xmax, 0.0, ymax)

    def spec(self) -> dict:
        return {"kind": "hex", "rows": self.rows, "cols": self.cols, "cell_size": self.cell_size}


def _inside_pointy_hex(d: NDArray[np.float64], radius: float) -> NDArray[np.bool_]:
    """Whether offsets ``d`` from a centre lie in a pointy-top hexagon of circumradius ``radius``."""
    x, y = np.abs(d[:, 0]), np.abs(d[:, 1])
    apothem = radius * _SQRT3 / 2.0
    eps = 1e-9 * radius
    return (x <= apothem + eps) & (x / _SQRT3 + y <= radius + eps)


def grid_from_spec(spec: dict) -> Grid:
    """Rebuild a grid from :meth:`Grid.spec` output; :class:`GridError` on a bad spec."""
    if not isinstance(spec, dict):
        raise GridError(f"grid spec {spec!r} is not a mapping with a 'kind' key.")
    kind = spec.get("kind")
    if not isinstance(kind, str):
        raise GridError(f"grid spec kind={kind!r} is not a string: use 'square' or 'hex'.")
    args = {k: v for k, v in spec.items() if k != "kind"}
    try:
        if kind == "square":
            return SquareGrid(**args)
        if kind == "hex":
            return HexGrid(**args)
    except TypeError as exc:
        raise GridError(f"grid spec {spec!r} has unexpected keys: {exc}.") from None
    raise GridError(f"grid kind {kind!r} is unknown: use 'square' or 'hex'.")
