"""Grids: ids, neighbours (against geometry), centres, locate, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.oracles import geometric_adjacency
from uavthreat_env import GridError, HexGrid, SquareGrid
from uavthreat_env.grid import grid_from_spec

GRIDS = [
    SquareGrid(4, 7, connectivity=4),
    SquareGrid(6, 3, connectivity=8, cell_size=2.5),
    HexGrid(5, 8),
    HexGrid(8, 5, cell_size=3.0),
]


@pytest.mark.parametrize("grid", GRIDS, ids=repr)
def test_grid__ids_round_trip(grid):
    for cell in range(grid.n_cells):
        r, c = grid.row_col(cell)
        assert cell == r * grid.cols + c == grid.index(r, c)


@pytest.mark.parametrize("grid", GRIDS, ids=repr)
def test_grid__neighbors_match_geometric_adjacency(grid):
    nb = grid.neighbors
    assert nb.shape == (grid.n_cells, grid.max_degree)
    table = {(i, int(j)) for i in range(grid.n_cells) for j in nb[i] if j >= 0}
    assert table == set(geometric_adjacency(grid))
    # each direction k has heading k * 360 / D and length step_lengths[k]
    ctr = grid.centers
    for i in range(grid.n_cells):
        for k, j in enumerate(nb[i]):
            if j < 0:
                continue
            d = ctr[j] - ctr[i]
            assert math.hypot(*d) == pytest.approx(grid.step_lengths[k])
            assert math.atan2(d[1], d[0]) % (2 * math.pi) == pytest.approx(
                grid.direction_angles[k] % (2 * math.pi), abs=1e-9
            )


@pytest.mark.parametrize("grid", GRIDS, ids=repr)
def test_grid__locate_finds_points_inside_each_cell(grid):
    rng = np.random.default_rng(0)
    for cell in range(grid.n_cells):
        poly = grid.cell_polygon(cell)
        ctr = poly.mean(axis=0)
        # points shrunk toward the centre from random boundary mixtures lie strictly inside
        w = rng.dirichlet(np.ones(len(poly)), size=20)
        pts = ctr + 0.98 * (w @ poly - ctr)
        assert (grid.locate(pts) == cell).all()
    xmin, xmax, ymin, ymax = grid.extent
    assert (grid.locate([[xmin - 1, ymin - 1], [xmax + 1, ymax + 1]]) == -1).all()


def test_hex_grid__odd_r_layout_documented_example():
    g = HexGrid(3, 3)
    assert g.neighbors[g.index(1, 1)].tolist() == [5, 8, 7, 3, 1, 2]
    assert g.neighbors[g.index(2, 1)].tolist() == [8, -1, -1, 6, 3, 4]
    assert g.circumradius == pytest.approx(1 / math.sqrt(3))


def test_grid__spec_round_trip_and_equality():
    for g in GRIDS:
        assert grid_from_spec(g.spec()) == g
    assert SquareGrid(3, 3) != SquareGrid(3, 3, connectivity=4)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: SquareGrid(0, 3), "rows=0 is not a positive integer"),
        (lambda: SquareGrid(3, 2.5), "cols=2.5 is not a positive integer"),
        (lambda: SquareGrid(3, 3, connectivity=6), "connectivity=6 is not supported"),
        (lambda: HexGrid(3, 3, cell_size=-1), "cell_size=-1 must be"),
        (lambda: HexGrid(1, 1), "single cell"),
        (lambda: SquareGrid(3, 3).index(3, 0), r"cell=\(3, 0\) is outside the 3x3 grid"),
        (lambda: SquareGrid(3, 3).row_col(9), "cell=9 is outside"),
        (lambda: grid_from_spec({"kind": "tri"}), "grid kind 'tri' is unknown"),
    ],
)
def test_grid__bad_input(make, match):
    with pytest.raises(GridError, match=match):
        make()
    assert issubclass(GridError, ValueError)
