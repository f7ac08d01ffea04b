"""Bad inputs of the simulation core (BatchSim, kinematics) and its memory bounds.

Every bad input is refused with a SimError (a ValueError) naming the argument; sizes whose state
is out of reach are refused before anything is allocated; the per-map tables are views of the
scenario's arrays and the compact neighbour table decodes to the grid's.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from uavthreat_env import HexGrid, RiskMap, Scenario, SquareGrid
from uavthreat_env import sim as sim_module
from uavthreat_env.kernels import decode_neighbors, encode_neighbors
from uavthreat_env.scenarios import make_scenario
from uavthreat_env.sim import (
    MAX_STATE_BYTES,
    BatchSim,
    SimError,
    paths_to_actions,
    state_bytes,
)


@pytest.fixture(scope="module")
def tiny():
    return make_scenario("tiny")


# ------------------------------------------------------------------------------ sizes
@pytest.mark.parametrize(
    "kwargs, name",
    [({"n_envs": 10**12}, "n_envs"), ({"n_envs": 1, "n_uavs": 10**9}, "n_uavs")],
)
def test_sim__sizes_out_of_reach_are_refused_before_allocating(tiny, kwargs, name):
    with pytest.raises(SimError, match=rf"{name}=.*MAX_STATE_BYTES"):
        BatchSim(tiny, **kwargs)


def test_sim__state_estimate_bounds_a_large_batch(tiny):
    n = tiny.grid.n_cells
    assert state_bytes(10, 3, n) == 10 * (2 * n + 48 + 128 * 3)
    # the largest batch under the limit is built; one more episode's worth of state is not
    per = state_bytes(1, 1, 4_000_000)
    assert MAX_STATE_BYTES // per < 2**20  # the limit is reachable on a big map
    g = SquareGrid(2000, 2000)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.0), 0, g.n_cells - 1)
    with pytest.raises(SimError, match="n_envs=.*GiB"):
        BatchSim(sc, MAX_STATE_BYTES // per + 1, 1)


# ------------------------------------------------------------------------------ options
@pytest.mark.parametrize(
    "option, value",
    [
        ("reward_weights", {"step_cost": "1"}),
        ("reward_weights", {"step_cost": True}),
        ("threat_speed", True),
        ("threat_speed", "0.5"),
        ("auto_reset", "no"),
        ("auto_reset", 1),
        ("auto_reset", None),
        ("reward_terms", "no"),
        ("draw_all_threats", "no"),
        ("draw_all_threats", 1),
    ],
)
def test_sim__options_of_the_wrong_type_are_refused(tiny, option, value):
    if option == "reward_weights":  # the message names the term: reward_weights['step_cost']='1'
        term, bad = next(iter(value.items()))
        want = re.escape(f"reward_weights[{term!r}]={bad!r}")
    else:
        want = re.escape(f"{option}={value!r}")
    with pytest.raises(SimError, match=want):
        BatchSim(tiny, 1, **{option: value})


@pytest.mark.parametrize("option", ["auto_reset", "reward_terms", "draw_all_threats"])
def test_sim__bool_options_still_take_bools(tiny, option):
    for value in (True, False, np.bool_(True)):
        sim = BatchSim(tiny, 2, **{option: value})
        assert sim.n_envs == 2


# ------------------------------------------------------------------------------ episode indices
@pytest.mark.parametrize(
    "call, name",
    [
        (lambda s: s.belief_p_kill(5), "episodes=5"),
        (lambda s: s.belief_p_kill([0, 7]), "index 7"),
        (lambda s: s.belief_p_kill([-1]), "index -1"),
        (lambda s: s.belief_p_kill([0.5]), r"episodes=\[0.5\]"),
        (lambda s: s.action_mask(3), "episodes=3"),
        (lambda s: s.true_threats(99), "b=99"),
        (lambda s: s.true_threats(-1), "b=-1"),
        (lambda s: s.patrol_cells(1.5), "b=1.5"),
        (lambda s: s.patrol_cells(True), "b=True"),
        (lambda s: s.belief_p_kill_of(2), "b=2"),
    ],
)
def test_sim__episode_indices_out_of_range_are_refused(tiny, call, name):
    sim = BatchSim(tiny, 2, seed=0)
    with pytest.raises(SimError, match=name):
        call(sim)


def test_sim__episode_indices_in_range_still_work(tiny):
    sim = BatchSim(tiny, 3, seed=0)
    assert sim.belief_p_kill(np.int64(2)).shape == (1, tiny.grid.n_cells)
    assert sim.belief_p_kill([0, 2]).shape == (2, tiny.grid.n_cells)
    assert sim.belief_p_kill([]).shape == (0, tiny.grid.n_cells)
    assert sim.true_threats(np.int32(1)).shape == (tiny.grid.n_cells,)
    assert sim.action_mask([1]).shape[0] == 1


# ------------------------------------------------------------------------------ paths
@pytest.mark.parametrize(
    "paths, name",
    [
        ([[0, 1.5]], r"paths\[0\]"),
        (None, "paths=None"),
        ("01", "paths='01'"),
        ([], "paths is empty"),
        ([[0, 1], []], r"paths\[1\] is empty"),
        ([[0, 99]], r"paths\[0\] has cell id 99"),
        ([[0, 2]], r"paths\[0\] moves from cell 0 to 2"),
    ],
)
def test_paths_to_actions__bad_paths_are_refused(paths, name):
    g = SquareGrid(3, 5)
    with pytest.raises(SimError, match=name):
        paths_to_actions(g, paths)
    with pytest.raises(SimError, match=name):
        paths_to_actions(g, paths, kinematics="turn-limited", initial_heading=0)


@pytest.mark.parametrize(
    "grid", [SquareGrid(4, 5), SquareGrid(4, 5, connectivity=4), HexGrid(5, 4)], ids=str
)
def test_paths_to_actions__directions_match_the_neighbour_table(grid):
    rng = np.random.default_rng(0)
    c, walk = 0, [0]
    for _ in range(40):  # a random walk, then its table without Grid.neighbors
        nb = grid.neighbors[c]
        c = int(rng.choice(nb[nb >= 0]))
        walk.append(c)
    table = paths_to_actions(grid, [walk])
    for s in range(len(walk) - 1):
        assert grid.neighbors[walk[s], table[s, 0]] == walk[s + 1]


# ------------------------------------------------------------------------------ memory
@pytest.mark.parametrize(
    "grid",
    [SquareGrid(5, 7), SquareGrid(6, 3, connectivity=4), HexGrid(5, 7), HexGrid(4, 6)],
    ids=lambda g: f"{type(g).__name__}{g.shape}{g.max_degree}",
)
def test_kernels__compact_neighbour_table_decodes_to_the_grids(grid):
    code, delta = encode_neighbors(grid)
    assert code.dtype == np.int32 and code.shape == (grid.n_cells,)
    got = decode_neighbors(code, delta, np.arange(grid.n_cells))
    np.testing.assert_array_equal(got, grid.neighbors)


def _fly(sim: BatchSim, grid) -> tuple:
    sim.reset(seed=3)
    res = sim.run(paths_to_actions(grid, [[0, 1, 2, 53, 104], [0, 51, 102, 103, 104]]))
    return res.arrived.copy(), res.neutralised.copy(), sim.exposure.copy(), sim.truth.copy()


def test_sim__per_map_tables_are_views_of_the_scenario_and_no_neighbour_table_is_built(
    monkeypatch,
):
    g = SquareGrid(40, 50)
    p = np.random.default_rng(0).uniform(0.0, 0.5, g.n_cells)
    sc = Scenario(g, RiskMap.from_kill_probability(g, p), 0, 104, n_uavs=2)
    copied = BatchSim(sc, 64, seed=0)  # a small map: one writable block (the fast form)
    assert not np.shares_memory(copied.belief_occupancy, sc.risk.p_occupied)
    monkeypatch.setattr(sim_module, "MAP_COPY_BYTES", 0)  # as on a big map: views only
    sim = BatchSim(sc, 64, seed=0)
    assert "neighbors" not in vars(g)  # the (n, D) int64 table is never built by the core
    for table, field in [
        (sim.belief_occupancy, sc.risk.p_occupied),
        (sim.p_kill_table, sc.risk.p_kill),
    ]:
        assert np.shares_memory(table, field)
    # both forms: the same draws and outcomes
    for a, b in zip(_fly(sim, g), _fly(copied, g), strict=True):
        np.testing.assert_array_equal(a, b)
    assert "neighbors" not in vars(g)
    np.testing.assert_array_equal(sim.neighbors, g.neighbors)  # on demand, the grid's table
    assert sc.risk.p_occupied.flags.writeable is False  # the scenario's arrays are untouched


def test_sim__moving_threats_get_their_valid_neighbour_tables():
    g = HexGrid(4, 5)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.3), 0, g.n_cells - 1, threat_speed=0.5)
    sim = BatchSim(sc, 6, seed=1)
    units = sim.truth.sum(axis=1).copy()
    rng = np.random.default_rng(0)
    for _ in range(20):
        before = sim.truth.copy()
        sim.step(rng.integers(0, g.max_degree, size=(6, 1)))
        np.testing.assert_array_equal(sim.truth.sum(axis=1), units)
        # a unit only moves to a neighbour: every occupied cell now was occupied or adjacent
        for b in range(6):
            came = np.zeros(g.n_cells, dtype=bool)
            occ = np.flatnonzero(before[b] > 0)
            came[occ] = True
            nb = g.neighbors[occ]
            came[nb[nb >= 0]] = True
            assert came[sim.truth[b] > 0].all()
