"""Tests of the scenario generators: the §8 map, threat areas, random areas and tiny."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from tests.fuzzing import examples
from uavthreat_env import HexGrid, Scenario, ScenarioError, SquareGrid
from uavthreat_env.scenarios import (
    GRID_KINDS,
    ThreatArea,
    paint_areas,
    paper_section8,
    random_areas,
    tiny,
)


# --------------------------------------------------------------------------- oracle
def oracle_path(scenario: Scenario, c: float) -> tuple[np.ndarray, float]:
    """Minimum Eq. 6/7 path by scipy's Dijkstra on an explicitly built digraph.

    Independent of ``planners``: weights are ``-log(1 - P(S_j)) + c`` written out here. A
    tiny epsilon per link makes ties (zero-risk plateaus at c = 0) resolve to fewest moves.
    """
    g, p = scenario.grid, scenario.risk.p_kill
    with np.errstate(divide="ignore"):
        w = -np.log1p(-p) + c
    nb = g.neighbors
    src = np.repeat(np.arange(g.n_cells), nb.shape[1])
    dst = nb.reshape(-1)
    ok = (dst >= 0) & np.isfinite(w[np.maximum(dst, 0)])
    m = sp.csr_matrix((w[dst[ok]] + 1e-9, (src[ok], dst[ok])), shape=(g.n_cells, g.n_cells))
    o, t = scenario.origin_cell, scenario.target_cell
    dist, pred = dijkstra(m, indices=o, return_predecessors=True)
    if not np.isfinite(dist[t]):
        return np.array([], dtype=np.int64), np.inf
    cells = [t]
    while cells[-1] != o:
        cells.append(int(pred[cells[-1]]))
    cells = np.array(cells[::-1])
    return cells, float(np.sum(w[cells[1:]]))


# ------------------------------------------------------------------------ paper §8
def test_scenarios__paper_layout():
    s = paper_section8()
    assert isinstance(s.grid, SquareGrid) and s.grid.shape == (30, 30) and s.grid.connectivity == 8
    assert s.origin == (29, 29) and s.target == (2, 4)
    p = s.risk.p_kill
    assert p[s.origin_cell] == 0.0 and p[s.target_cell] == 0.0
    assert np.all(p < 1.0) and p.max() > 0.5
    # Five separate areas of non-zero risk, zero elsewhere (§8: "5 areas").
    _, n_areas = ndimage.label(s.grid.as_image(p) > 0, structure=np.ones((3, 3)))
    assert n_areas == 5
    assert s.risk.model == "latent" and s.name == "paper"


def test_scenarios__paper_seeded():
    a, b, c = paper_section8(0), paper_section8(0), paper_section8(1)
    assert np.array_equal(a.risk.p_kill, b.risk.p_kill)
    assert not np.array_equal(a.risk.p_kill, c.risk.p_kill)
    # Same areas (support), different uniform draws.
    assert np.array_equal(a.risk.p_kill > 0, c.risk.p_kill > 0)
    assert paper_section8(seed=np.random.default_rng(0)).risk.equals(a.risk)


def test_scenarios__paper_model_argument():
    s = paper_section8(model="independent")
    assert s.risk.model == "independent"
    assert np.allclose(s.risk.p_kill, paper_section8().risk.p_kill)
    with pytest.raises(ScenarioError, match="model='both'"):
        paper_section8(model="both")


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_scenarios__paper_detour_at_c0_and_shortcut_at_c01(seed):
    """Figures 6.5 / 6.6: c = 0 detours through zero risk; c = 0.1 is shorter but risky."""
    s = paper_section8(seed)
    p = s.risk.p_kill
    safe, safe_cost = oracle_path(s, 0.0)
    short, _ = oracle_path(s, 0.1)
    assert safe_cost < 1e-6 and np.all(p[safe] == 0.0)
    direct_moves = max(abs(29 - 2), abs(29 - 4))  # Chebyshev distance on square-8
    assert len(safe) - 1 > direct_moves + 10  # a non-direct route
    assert len(short) < len(safe)
    assert np.any(p[short] > 0.0)


def test_scenarios__paint_areas_overlap_and_errors():
    g = SquareGrid(3, 3)
    rng = np.random.default_rng(0)
    both = [ThreatArea((1.5, 1.5), (0.6, 0.6), p_low=0.5, p_high=0.5)] * 2
    p = paint_areas(g, both, rng)
    assert p[4] == 0.5 and np.count_nonzero(p) == 1  # overlaps keep the larger value
    mixed = [
        ThreatArea((1.5, 1.5), (0.6, 0.6), p_low=0.2, p_high=0.2),
        ThreatArea((1.5, 1.5), (1.6, 0.6), p_low=0.4, p_high=0.4),
    ]
    assert paint_areas(g, mixed, rng).reshape(3, 3)[1].tolist() == [0.4, 0.4, 0.4]
    rect = paint_areas(
        g, [ThreatArea((1.5, 1.5), (1.4, 0.4), shape="rectangle", p_low=1, p_high=1)], rng
    )
    assert rect.reshape(3, 3)[1].tolist() == [1.0, 1.0, 1.0] and rect.sum() == 3.0
    with pytest.raises(ScenarioError, match="p_low"):
        paint_areas(g, [ThreatArea((1, 1), (1, 1), p_low=0.8, p_high=0.2)], rng)
    with pytest.raises(ScenarioError, match="radii"):
        paint_areas(g, [ThreatArea((1, 1), (0.0, 1))], rng)
    with pytest.raises(ScenarioError, match="shape='star'"):
        paint_areas(g, [ThreatArea((1, 1), (1, 1), shape="star")], rng)
    with pytest.raises(ScenarioError, match=r"areas\[0\].p_high=True is not a real number"):
        paint_areas(g, [ThreatArea((1, 1), (1, 1), p_low=0.0, p_high=True)], rng)
    with pytest.raises(ScenarioError, match=r"areas\[1\].p_low=-0.1 is out of range"):
        paint_areas(g, [both[0], ThreatArea((1, 1), (1, 1), p_low=-0.1, p_high=0.2)], rng)


# -------------------------------------------------------------------- random areas
@pytest.mark.parametrize("kind", GRID_KINDS)
def test_scenarios__random_areas_grid_kinds(kind):
    s = random_areas(12, 17, k=4, seed=5, grid=kind)
    assert s.grid.shape == (12, 17)
    assert isinstance(s.grid, HexGrid) == (kind == "hex")
    if kind != "hex":
        assert s.grid.connectivity == int(kind[-1])
    assert s.origin == (11, 16) and s.target == (0, 0)
    p = s.risk.p_kill
    assert p[s.origin_cell] == 0.0 and p[s.target_cell] == 0.0
    assert 0 < np.count_nonzero(p) < s.grid.n_cells and np.all(p < 0.9)


@settings(max_examples=examples(25), deadline=None)
@given(
    rows=st.integers(2, 15),
    cols=st.integers(2, 15),
    k=st.integers(0, 8),
    seed=st.integers(0, 2**31),
    kind=st.sampled_from(GRID_KINDS),
    p_max=st.floats(0.01, 1.0),
)
def test_scenarios__random_areas_always_reachable_and_seeded(rows, cols, k, seed, kind, p_max):
    s = random_areas(rows, cols, k=k, seed=seed, grid=kind, p_max=p_max)
    p = s.risk.p_kill
    assert np.all(p < 1.0) and np.all(p <= p_max)
    _, cost = oracle_path(s, 0.1)
    assert np.isfinite(cost)
    again = random_areas(rows, cols, k=k, seed=seed, grid=kind, p_max=p_max)
    assert np.array_equal(again.risk.p_kill, p)


def test_scenarios__random_areas_options():
    s = random_areas(
        10, 10, k=3, seed=1, origin=(5, 5), target=(0, 9), model="independent", n_uavs=3
    )
    assert s.origin == (5, 5) and s.target == (0, 9) and s.n_uavs == 3
    assert s.risk.model == "independent"
    walls = random_areas(20, 20, k=4, seed=2, walls=True)
    pw = walls.risk.p_kill
    assert np.any(pw == 1.0) and set(np.unique(pw)) <= {0.0, 1.0}
    assert pw[walls.origin_cell] == 0.0 and pw[walls.target_cell] == 0.0
    assert not np.array_equal(random_areas(seed=1).risk.p_kill, random_areas(seed=2).risk.p_kill)


def test_scenarios__random_areas_takes_its_options_by_keyword():
    by_position = random_areas(9, 8, 3, seed=4)  # rows, cols, k may be positional
    by_name = random_areas(rows=9, cols=8, k=3, seed=4)
    assert np.array_equal(by_position.risk.p_kill, by_name.risk.p_kill)
    with pytest.raises(TypeError):
        random_areas(9, 8, 3, 4)  # the seed and the other options only by keyword


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grid": "tri"}, "grid='tri'"),
        ({"k": -1}, "k=-1"),
        ({"k": 2.5}, "k=2.5"),
        ({"p_max": 0.0}, "p_max=0.0"),
        ({"p_max": 1.5}, "p_max=1.5"),
        ({"p_max": "x"}, "p_max='x'"),
        ({"model": "worst"}, "model='worst'"),
        ({"seed": -3}, "seed=-3"),
        ({"seed": 1.5}, "seed=1.5"),
        ({"origin": (40, 0)}, r"origin=\(40, 0\)"),
        ({"origin": (0, 0)}, "same cell"),
        ({"rows": 0}, "rows=0"),
    ],
)
def test_scenarios__random_areas_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        random_areas(**kwargs)


# ------------------------------------------------------------------------------ tiny
def test_scenarios__tiny_has_risky_direct_route_and_safe_detour():
    s = tiny()
    assert s.grid.shape == (5, 7) and s.origin == (0, 0) and s.target == (0, 6)
    p = s.risk.p_kill
    direct = [s.grid.index(0, c) for c in range(7)]
    assert np.sum(p[direct] > 0) == 3  # the straight route crosses the threat
    for c in (0.0, 0.1):
        cells, cost = oracle_path(s, c)
        assert np.all(p[cells] == 0.0)  # the chosen route is the zero-risk detour
        assert len(cells) - 1 > 6
        assert cost == pytest.approx(c * (len(cells) - 1), abs=1e-6)
    assert tiny(model="independent").risk.model == "independent"


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda g, r: paint_areas(g, [ThreatArea((np.nan, 0), (1, 1))], r), r"center=nan"),
        (lambda g, r: paint_areas(g, [ThreatArea((1, 1), (np.nan, 1))], r), r"radii=nan"),
        (lambda g, r: paint_areas(g, [ThreatArea((1, 1), (1, 1), angle=np.inf)], r), "angle=inf"),
        (lambda g, r: paint_areas(g, [ThreatArea((1, 1, 1), (1, 1))], r), "not a pair"),
        (lambda g, r: paint_areas(g, [1], r), r"areas\[0\]=1 is not a ThreatArea"),
        (lambda g, r: paint_areas(g, [], None), "rng=None is not a numpy Generator"),
        (lambda g, r: paint_areas(None, [], r), "grid=None is not a SquareGrid"),
    ],
)
def test_scenarios__paint_areas_refuses_what_would_paint_nothing_or_crash(call, match):
    """A NaN centre or radius had painted an all-zero map without a word."""
    with pytest.raises(ScenarioError, match=match):
        call(SquareGrid(3, 3), np.random.default_rng(0))
