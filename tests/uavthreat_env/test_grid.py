"""Grids: ids, neighbours (against geometry), centres, locate, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.oracles import geometric_adjacency
from uavthreat_env import GridError, HexGrid, RiskMap, SquareGrid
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


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: SquareGrid(3, 3).neighbor(0, 99), r"direction=99 is out of range.*\[0, 8\)"),
        (lambda: HexGrid(3, 3).neighbor(0, 6), r"direction=6 is out of range.*\[0, 6\)"),
        (lambda: SquareGrid(3, 3).neighbor(0, -1), "direction=-1 is out of range"),
        (lambda: SquareGrid(3, 3).neighbor(0, 1.0), "direction=1.0 is not an integer"),
        (lambda: SquareGrid(3, 3).neighbor(0.0, 1), "cell=0.0 is not a flat cell id"),
        (lambda: SquareGrid(3, 3, connectivity=8.0), "connectivity=8.0 is not supported"),
        (lambda: SquareGrid(3, 3, connectivity=True), "connectivity=True is not supported"),
        (lambda: SquareGrid(3, 3, cell_size="2"), "cell_size='2' is not a real number"),
        (lambda: SquareGrid(3, 3, cell_size=float("inf")), "cell_size=inf must be"),
        (lambda: SquareGrid(True, 3), "rows=True is not a positive integer"),
        (lambda: SquareGrid(3, 3).endpoints((0, 0), 0), r"same cell \(0, 0\)"),
        (lambda: SquareGrid(3, 3).endpoints((0, 0), (3, 3)), r"target=\(3, 3\) is outside"),
    ],
)
def test_grid__bad_arguments_raise_grid_error_naming_them(make, match):
    with pytest.raises(GridError, match=match):
        make()


def test_grid__neighbor_in_every_direction_matches_the_table():
    for g in GRIDS:
        for cell in (0, g.n_cells // 2, g.n_cells - 1):
            got = [g.neighbor(cell, k) for k in range(g.max_degree)]
            assert got == g.neighbors[cell].tolist()


def test_grid__endpoints_accept_pairs_and_flat_ids_and_raise_the_given_error():
    g = SquareGrid(3, 4)
    assert g.endpoints((2, 3), 0) == (11, 0)
    assert g.endpoints(np.int64(5), (0, 1)) == (5, 1)

    class MissionError(ValueError):
        pass

    with pytest.raises(MissionError, match="same cell"):
        g.endpoints(5, (1, 1), error=MissionError)


def test_grid__refuses_a_cell_size_whose_coordinates_would_overflow():
    from uavthreat_env.grid import MAX_CELL_SIZE

    for kind in (SquareGrid, HexGrid):
        with pytest.raises(GridError, match="cell_size"):
            kind(3, 3, cell_size=1e308)
        assert kind(3, 3, cell_size=MAX_CELL_SIZE).cell_size == MAX_CELL_SIZE


def test_grid__refuses_a_cell_size_too_small_to_refine_and_refines_the_smallest():
    """A subnormal side was accepted and refinement then failed with numpy's own words."""
    from planners import plan_path, refine_path
    from uavthreat_env.grid import MIN_CELL_SIZE

    for kind in (SquareGrid, HexGrid):
        for tiny in (1e-320, 1e-15, MIN_CELL_SIZE / 2):
            with pytest.raises(GridError, match=r"cell_size=.*is below 1e-06 m"):
                kind(3, 3, cell_size=tiny)
        lengths = []
        for size in (1.0, MIN_CELL_SIZE):  # the geometry scales with the cell: so must the curve
            g = kind(5, 7, cell_size=size)
            risk = RiskMap.from_kill_probability(g, np.full(35, 0.1))
            path = plan_path(risk, (0, 0), (4, 6))
            lengths.append(refine_path(g, path, r_min=0.2 * size).length / size)
        assert lengths[1] == pytest.approx(lengths[0], rel=1e-9)
