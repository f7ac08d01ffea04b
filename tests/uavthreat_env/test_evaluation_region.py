"""monte_carlo simulates only the cells of its paths (BatchSim ``region``): the same reports,
count for count and bit for bit, as the whole-map simulator, with state sized by the paths."""

from __future__ import annotations

import numpy as np
import pytest

import uavthreat_env.evaluation as evaluation
import uavthreat_env.sim as sim_module
from planners.team.strategies import team_paths
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.evaluation import DEFAULT_CHUNK, monte_carlo
from uavthreat_env.scenario import MapEvent
from uavthreat_env.scenarios import paper_dynamic, paper_section8, random_areas
from uavthreat_env.sim import BatchSim, SimError

from .evaluation_cases import random_general_risk


@pytest.fixture
def sims(monkeypatch):
    """The simulators monte_carlo builds, in order (a recording BatchSim)."""
    made: list[BatchSim] = []

    class Recorded(BatchSim):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(sim_module, "BatchSim", Recorded)
    return made


def region_and_whole_map(monkeypatch, sc, paths, episodes, **kwargs):
    """monte_carlo as it runs, then with the whole map simulated (the code before regions)."""
    compact = monte_carlo(sc, paths, episodes, progress=False, **kwargs)
    with monkeypatch.context() as mp:
        mp.setattr(evaluation, "_path_region", lambda sc, paths: None)
        whole = monte_carlo(sc, paths, episodes, progress=False, **kwargs)
    return compact, whole


def assert_identical(a, b):
    assert a.counts.tolist() == b.counts.tolist()
    assert a.mean_flight_time == b.mean_flight_time  # bit for bit
    assert a.mean_exposure == b.mean_exposure
    assert a.chunk_size == b.chunk_size and a.seed == b.seed


def distinct_cells(paths) -> int:
    cells = [np.asarray(getattr(p, "cells", p)) for p in paths]
    return int(np.unique(np.concatenate(cells)).size)


def planned(sc, m=3, strategy="disjoint"):
    kw = {"penalty": 0.05} if strategy == "sequential-penalty" else {}
    return team_paths(sc.risk, sc.origin, sc.target, m, strategy, c=0.1, **kw)


PRIOR = paper_section8(0, model="latent", n_uavs=3)
# at c = 0 the paths take the zero-risk routes round the band, which the event closes
ZERO_RISK = [
    p.cells for p in team_paths(PRIOR.risk, PRIOR.origin, PRIOR.target, 3, "disjoint", c=0.0)
]


def section8(name):
    if name in ("latent", "independent"):
        return paper_section8(0, model=name, n_uavs=3)
    model = "independent" if name.endswith("independent") else "latent"
    sc = paper_dynamic(0, trigger="step", model=model, n_uavs=3)
    if name.startswith("events-cell"):  # UAV 1 entering its ninth cell reports the change
        (ev,) = sc.events
        sc = sc.replace(events=(MapEvent(ev.risk, uav=1, cell=int(ZERO_RISK[1][8])),))
    return sc


SECTION8 = ["latent", "independent", "events-step", "events-cell", "events-step-independent"]


@pytest.mark.parametrize("name", SECTION8)
@pytest.mark.parametrize("chunk_size", [None, 777])
def test_monte_carlo__section8_region_equals_whole_map(monkeypatch, sims, name, chunk_size):
    sc = section8(name)
    paths = ZERO_RISK if name.startswith("events") else planned(PRIOR)
    a, b = region_and_whole_map(monkeypatch, sc, paths, 20_003, seed=1, chunk_size=chunk_size)
    assert_identical(a, b)
    assert a.chunk_size == (chunk_size or DEFAULT_CHUNK)  # the defaults' batch is unchanged
    assert sims[0].n_cells == distinct_cells(paths) < sc.grid.n_cells  # the paths' cells
    assert sims[1].n_cells == sc.grid.n_cells  # the whole map
    if name.startswith("events"):  # the event fires and changes the outcome
        calm = monte_carlo(PRIOR.replace(risk=sc.risk), paths, 2000, seed=1, progress=False)
        assert calm.p_all > 0.9 > a.p_all


def big_maps():
    g = SquareGrid(200, 200)
    yield "latent", random_areas(200, 200, k=5, seed=3, n_uavs=3)
    yield "independent", random_areas(200, 200, k=5, seed=4, model="independent", n_uavs=3)
    risk = random_general_risk(g, np.random.default_rng(5))
    yield "general", Scenario(g, risk, (199, 0), (0, 199), n_uavs=3)
    yield "hex", random_areas(60, 70, k=5, seed=6, grid="hex", n_uavs=3)


@pytest.mark.parametrize("name,sc", list(big_maps()), ids=[n for n, _ in big_maps()])
def test_monte_carlo__region_equals_whole_map_on_larger_maps(monkeypatch, sims, name, sc):
    paths = planned(sc, strategy="sequential-penalty")  # paths that may share cells
    kw = {"seed": 7, "chunk_size": 500, "memory_budget": None}  # the same batches for both
    a, b = region_and_whole_map(monkeypatch, sc, paths, 3001, **kw)
    assert_identical(a, b)
    assert sims[0].truth.shape == (500, distinct_cells(paths))
    assert sims[1].truth.shape == (500, sc.grid.n_cells)
    cut = region_and_whole_map(monkeypatch, sc, paths, 1001, max_cycles=40, **kw)
    assert_identical(*cut)  # truncated flights too
    assert cut[0].mean_flight_time <= 40


def test_monte_carlo__state_and_batches_sized_by_the_path_cells_on_a_large_map(sims):
    g = SquareGrid(1000, 1000)
    risk = RiskMap.from_kill_probability(g, 0.01)
    path = [g.index(500, 480 + i) for i in range(41)]  # the 41-cell path of the defect report
    rep = monte_carlo(risk, [path], 5000, seed=0, progress=False)
    (sim,) = sims
    assert sim.n_cells == 41 and sim.region.tolist() == sorted(path)
    assert sim.truth.shape == (DEFAULT_CHUNK, 41)  # not (8, 10**6) as when the map counted
    assert sim.p_kill_table.shape == (1, 41)  # per-cell tables of the region too
    assert rep.chunk_size == DEFAULT_CHUNK
    exact = evaluation.exact_outcome(risk, [path])
    assert abs(rep.distribution[1] - exact[1]) < 4 * np.sqrt(exact[1] * exact[0] / 5000)


def corridor(p_kill_on_path: float = 0.2):
    """A 5 x 12 latent map, the path along row 2 from column 0 to 11."""
    g = SquareGrid(5, 12)
    p = np.full((5, 12), 0.1)
    p[2] = p_kill_on_path
    p[2, 0] = p[2, 11] = 0.0
    risk = RiskMap.from_kill_probability(g, p)
    return g, risk, [g.index(2, c) for c in range(12)]


def test_monte_carlo__whole_map_when_an_event_closes_a_path_cell(monkeypatch, sims):
    g, risk, path = corridor()
    closed = np.array(risk.p_kill).reshape(5, 12)
    closed[2, 6] = 1.0  # an impassable cell on the path: the move is masked, the UAV stays
    ev = MapEvent(RiskMap.from_kill_probability(g, closed), step=3)
    sc = Scenario(g, risk, (2, 0), (2, 11), events=(ev,))
    rep = monte_carlo(sc, [path], 2000, seed=0, progress=False)
    assert sims[0].n_cells == g.n_cells  # the UAV may leave its path: the whole map
    assert rep.mean_flight_time > 0
    # an event that keeps every path cell passable leaves the region in use
    open_ev = MapEvent(RiskMap.from_kill_probability(g, np.minimum(closed, 0.9)), step=3)
    a, b = region_and_whole_map(monkeypatch, sc.replace(events=(open_ev,)), [path], 2000, seed=0)
    assert_identical(a, b)
    assert sims[1].n_cells == len(path)


@pytest.mark.parametrize("on_schedule", [False, True])
def test_monte_carlo__patrols_on_the_path(monkeypatch, sims, on_schedule):
    g, risk, path = corridor()
    # a unit between (2, 5) and (1, 5): the UAV enters (2, 5) at step 4, when an on-schedule
    # unit is there (route[4 % 2] = route[0])
    c, off = g.index(2, 5), g.index(1, 5)
    route = (c, off) if on_schedule else (off, c)
    sc = Scenario(g, risk, (2, 0), (2, 11), patrols=(route,))
    a, b = region_and_whole_map(monkeypatch, sc, [path], 3000, seed=2)
    assert_identical(a, b)
    # latent: a unit makes its cell impassable, so meeting it masks the move (whole map)
    assert sims[0].n_cells == (g.n_cells if on_schedule else len(path))
    # general risk: a unit detects with P(D|E) < 1, no move is masked (region, patrol drawn)
    soft = RiskMap(g, risk.p_occupied, 0.7, 0.05, 0.9)
    a, b = region_and_whole_map(monkeypatch, sc.replace(risk=soft), [path], 3000, seed=2)
    assert_identical(a, b)
    assert sims[2].n_cells == len(path)


def test_sim__region_matches_the_whole_grid_step_by_step():
    sc = random_areas(40, 40, k=5, seed=1, model="independent", n_uavs=2)
    paths = [p.cells for p in planned(sc, 2)]
    region = np.unique(np.concatenate(paths))
    table = sim_module.paths_to_actions(sc.grid, paths)
    full = BatchSim(sc, 64, seed=3, max_cycles=len(table))
    part = BatchSim(sc, 64, seed=3, max_cycles=len(table), region=region)
    assert part.origin == int(np.searchsorted(region, sc.origin_cell))
    for s in range(len(table)):
        step = np.broadcast_to(table[s], (64, 2)).copy()
        full.step(step)
        part.step(step)
        np.testing.assert_array_equal(region[part.position], full.position)
        for name in ("active", "arrived", "neutralised", "exposure", "flight_time"):
            np.testing.assert_array_equal(getattr(part, name), getattr(full, name))
        drawn = full.truth[:, region]
        np.testing.assert_array_equal(part.truth, drawn)
    assert part.neighbors.shape == (region.size, 8)
    assert part.action_mask().shape == (64, 2, 8)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"region": [0, 1]}, "does not hold the target"),
        ({"region": [1, 2, 3]}, "does not hold the origin"),
        ({"region": [0, 3, 99]}, "outside"),
        ({"region": [0.0, 3.0]}, "type"),
        ({"region": [0, 3], "threat_speed": 0.1}, "static threats"),
        ({"region": [0, 3], "report_every": 2}, "static threats"),
    ],
)
def test_sim__bad_region_refused(kwargs, match):
    g = SquareGrid(2, 2)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.1), (0, 0), (1, 1))
    with pytest.raises(SimError, match=match):
        BatchSim(sc, 4, **kwargs)
