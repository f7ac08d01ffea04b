"""The ``"egocentric"`` observation (uavthreat_env.observations): the whole map re-centred on
the UAV, checked against the grids' geometry (cell centres), and the same data in every API."""

from __future__ import annotations

import numpy as np
import pytest

from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.grid import HexGrid
from uavthreat_env.observations import (
    EGOCENTRIC_CHANNELS,
    egocentric_centre,
    egocentric_shape,
    observation_box,
    observations,
)
from uavthreat_env.sim import BatchSim

BELIEF, OWN, TEAMMATES, TARGET, OUTSIDE = range(5)


def scenario(kind: str = "square", rows: int = 5, cols: int = 6, n_uavs: int = 3) -> Scenario:
    """A map with distinct beliefs per cell (so a misplaced cell shows), risk-free along the
    bottom row and the last column (a scripted flight there survives)."""
    g = SquareGrid(rows, cols) if kind == "square" else HexGrid(rows, cols)
    p = np.zeros((rows, cols))
    p[: rows - 1, : cols - 1] = np.linspace(0.05, 0.6, (rows - 1) * (cols - 1)).reshape(
        rows - 1, cols - 1
    )
    return Scenario(
        g,
        RiskMap.from_kill_probability(g, p),
        (rows - 1, 0),
        (0, cols - 1),
        n_uavs=n_uavs,
        time_limit=40,
    )


def image_offset_xy(grid, dR: int, dC: int) -> tuple[float, float]:
    """(dx, dy) [m] between the image cells (R0 + dR, C0 + dC) and (R0, C0), by the layout the
    module doc gives (hex: rows at an odd distance from the centre sit half a cell east)."""
    s = grid.cell_size
    if grid.kind == "hex":
        return s * (dC + 0.5 * (dR % 2)), s * (np.sqrt(3) / 2) * dR
    return s * dC, s * dR


def where_in_image(grid, cell: int, uav: int) -> tuple[int, int]:
    """The image cell that shows ``cell`` to a UAV in ``uav``: the one whose offset from the
    centre is the displacement between the two cells' centres."""
    R0, C0 = egocentric_centre(grid)
    H, W = egocentric_shape(grid)
    d = grid.centers[cell] - grid.centers[uav]
    hits = [
        (R, C)
        for R in range(H)
        for C in range(W)
        if np.allclose(image_offset_xy(grid, R - R0, C - C0), d, atol=1e-9)
    ]
    assert len(hits) == 1, (cell, uav, hits)  # every map cell is in view, exactly once
    return hits[0]


def sim_at(sc: Scenario, cells: list[int], seed: int = 0) -> BatchSim:
    """A one-episode simulator whose UAVs sit in ``cells``."""
    sim = BatchSim(sc, 1, seed=seed)
    sim.reset(seed)
    sim.position[0, : len(cells)] = cells
    return sim


@pytest.mark.parametrize("kind", ["square", "hex"])
def test_egocentric__shape_and_centre(kind):
    g = scenario(kind).grid
    H, W = egocentric_shape(g)
    assert H == 2 * g.rows - 1
    assert W == (2 * g.cols if kind == "hex" else 2 * g.cols - 1)
    assert egocentric_centre(g) == ((H - 1) // 2, g.cols if kind == "hex" else g.cols - 1)
    box = observation_box("egocentric", g)
    assert box.shape == (len(EGOCENTRIC_CHANNELS) + 1, H, W)  # + the identity channel


@pytest.mark.parametrize("kind", ["square", "hex"])
@pytest.mark.parametrize("rows", [4, 5])  # even and odd row counts (hex parity)
def test_egocentric__every_cell_at_its_geometric_offset(kind, rows):
    """From every UAV cell: the centre is the UAV's own cell, each map cell's belief sits at the
    image cell of its displacement, the target too, and everything else is padding (belief 1,
    outside 1); map cells read outside 0."""
    sc = scenario(kind, rows=rows, cols=4, n_uavs=1)
    g = sc.grid
    R0, C0 = egocentric_centre(g)
    for uav in range(g.n_cells):
        sim = sim_at(sc, [uav])
        ps = sim.belief_p_kill_of(0)
        o, _ = observations(sim, np.zeros(1, np.int64), np.zeros(1, np.int64), "egocentric")
        o = o[0]
        own = np.zeros(o.shape[1:], np.float32)
        own[R0, C0] = 1.0
        np.testing.assert_array_equal(o[OWN], own)
        seen = np.zeros(o.shape[1:], bool)
        for cell in range(g.n_cells):
            R, C = where_in_image(g, cell, uav)
            seen[R, C] = True
            assert o[BELIEF, R, C] == np.float32(ps[cell])
        assert (o[OUTSIDE][seen] == 0.0).all() and (o[OUTSIDE][~seen] == 1.0).all()
        assert (o[BELIEF][~seen] == 1.0).all()
        tgt = np.zeros(o.shape[1:], np.float32)
        tgt[where_in_image(g, sim.target, uav)] = 1.0
        np.testing.assert_array_equal(o[TARGET], tgt)
        assert (o[TEAMMATES] == 0.0).all()  # a single UAV has no teammates


@pytest.mark.parametrize("kind", ["square", "hex"])
def test_egocentric__teammates_and_identity(kind):
    sc = scenario(kind, n_uavs=3)
    g = sc.grid
    cells = [g.index(1, 1), g.index(2, 4), g.index(4, 0)]
    sim = sim_at(sc, cells)
    o, _ = observations(sim, np.zeros(3, np.int64), np.arange(3), "egocentric")
    for i in range(3):
        mates = np.zeros(o.shape[2:], np.float32)
        for k in range(3):
            if k != i:
                mates[where_in_image(g, cells[k], cells[i])] = 1.0
        np.testing.assert_array_equal(o[i, TEAMMATES], mates)
        np.testing.assert_array_equal(o[i, -1], np.float32((i + 1) / 3))  # identity plane
        assert observation_box("egocentric", g).contains(o[i])
    assert len({float(o[i, -1, 0, 0]) for i in range(3)}) == 3
    # a teammate that has finished is not shown
    sim.active[0, 1] = False
    o2, _ = observations(sim, np.zeros(1, np.int64), np.zeros(1, np.int64), "egocentric")
    assert o2[0, TEAMMATES].sum() == 1.0


def test_egocentric__a_move_shifts_the_image():
    """Translation equivariance: after one move east the map content shifts one column west."""
    sc = scenario("square", n_uavs=1)
    g = sc.grid
    a = sim_at(sc, [g.index(2, 2)])
    b = sim_at(sc, [g.index(2, 3)])
    z = np.zeros(1, np.int64)
    oa = observations(a, z, z, "egocentric")[0][0]
    ob = observations(b, z, z, "egocentric")[0][0]
    for ch in (BELIEF, TARGET, OUTSIDE):
        np.testing.assert_array_equal(ob[ch][:, :-1], oa[ch][:, 1:])


def test_egocentric__turn_limited_heading_planes():
    sc = scenario("square", n_uavs=1)
    sim = BatchSim(sc, 1, seed=0, kinematics="turn-limited")
    sim.reset(0)
    z = np.zeros(1, np.int64)
    o, mask = observations(sim, z, z, "egocentric")
    D = sc.grid.max_degree
    assert o.shape[1] == len(EGOCENTRIC_CHANNELS) + D + 1 and mask.shape == (1, 3)
    heads = o[0, len(EGOCENTRIC_CHANNELS) : len(EGOCENTRIC_CHANNELS) + D]
    h = int(sim.heading[0, 0])
    assert (heads[h] == 1.0).all() and heads.sum() == heads[h].size
    box = observation_box("egocentric", sc.grid, kinematics="turn-limited")
    assert box.contains(o[0])
