"""Tests of uavthreat_env.scenarios: the §8 map, random areas, tiny, the registry, the file format."""

from __future__ import annotations

import json
import os
import zipfile

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from uavthreat_env import HexGrid, MapEvent, RiskMap, Scenario, ScenarioError, SquareGrid
from uavthreat_env.scenarios import (
    FORMAT_NAME,
    FORMAT_VERSION,
    GRID_KINDS,
    ScenarioFileError,
    ThreatArea,
    load_scenario,
    make_scenario,
    paint_areas,
    paper_section8,
    random_areas,
    register_scenario,
    save_scenario,
    scenario_names,
    tiny,
    unregister_scenario,
)

_RISK_FIELDS = (
    "p_occupied",
    "p_detect_given_threat",
    "p_detect_given_clear",
    "p_kill_given_detect",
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


def scenarios_equal(a: Scenario, b: Scenario) -> bool:
    def risk_eq(x: RiskMap, y: RiskMap) -> bool:
        return x.grid == y.grid and all(
            np.array_equal(getattr(x, f), getattr(y, f)) for f in _RISK_FIELDS
        )

    return (
        a.grid == b.grid
        and risk_eq(a.risk, b.risk)
        and (a.origin, a.target, a.n_uavs, a.time_limit, a.name)
        == (b.origin, b.target, b.n_uavs, b.time_limit, b.name)
        and a.threat_speed == b.threat_speed
        and a.patrols == b.patrols
        and len(a.events) == len(b.events)
        and all(
            (e.step, e.uav, e.cell) == (f.step, f.uav, f.cell) and risk_eq(e.risk, f.risk)
            for e, f in zip(a.events, b.events, strict=True)
        )
    )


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


@settings(max_examples=25, deadline=None)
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


# -------------------------------------------------------------------------- registry
def test_scenarios__registry_names_and_make():
    assert {"paper", "random-areas", "tiny"} <= set(scenario_names())
    assert scenario_names() == sorted(scenario_names())
    assert make_scenario("paper", seed=3).risk.equals(paper_section8(3).risk)
    assert make_scenario("random-areas", rows=8, cols=9, grid="hex").grid == HexGrid(8, 9)
    assert make_scenario("tiny").name == "tiny"


def test_scenarios__registry_unknown_name_lists_known():
    with pytest.raises(ScenarioError) as err:
        make_scenario("papr")
    msg = str(err.value)
    assert "'papr'" in msg and all(n in msg for n in ("paper", "random-areas", "tiny"))


def test_scenarios__registry_bad_parameter():
    with pytest.raises(ScenarioError, match=r"tiny.*\['seed'\].*model"):
        make_scenario("tiny", seed=1)


def test_scenarios__register_new_and_duplicates():
    def mine(n_uavs: int = 1) -> Scenario:
        return tiny(n_uavs=n_uavs).replace(name="mine")

    register_scenario("test-mine", mine)
    try:
        assert "test-mine" in scenario_names()
        assert make_scenario("test-mine", n_uavs=2).n_uavs == 2
        with pytest.raises(ScenarioError, match="already registered"):
            register_scenario("test-mine", mine)
        register_scenario("test-mine", lambda: 42, overwrite=True)
        with pytest.raises(ScenarioError, match="returned int"):
            make_scenario("test-mine")
    finally:
        unregister_scenario("test-mine")
    assert "test-mine" not in scenario_names()
    with pytest.raises(ScenarioError, match="not registered"):
        unregister_scenario("test-mine")
    with pytest.raises(ScenarioError, match="not callable"):
        register_scenario("test-x", 3)
    with pytest.raises(ScenarioError, match="name="):
        register_scenario("x.npz", tiny)


def test_scenarios__make_scenario_loads_files(tmp_path):
    path = tmp_path / "t.npz"
    save_scenario(tiny(), path)
    assert scenarios_equal(make_scenario(str(path)), tiny())
    assert scenarios_equal(make_scenario(path), tiny())
    with pytest.raises(ScenarioError, match="takes no parameters"):
        make_scenario(str(path), seed=1)
    with pytest.raises(ScenarioFileError, match="no such file"):
        make_scenario(str(tmp_path / "missing.npz"))


# ----------------------------------------------------------------------- file format
def _rich_scenario() -> Scenario:
    """A hex scenario with events of both triggers, patrols and every field set."""
    base = random_areas(6, 9, k=2, seed=4, grid="hex", model="independent")
    g = base.grid
    general = RiskMap(g, 0.3, 0.8, 0.05, np.linspace(0.1, 0.9, g.n_cells))
    events = (
        MapEvent(base.risk.with_p_kill([3, 4], 0.7), step=5),
        MapEvent(general, uav=1, cell=g.index(2, 3)),
    )
    route = (g.index(1, 1), g.index(1, 2), g.index(1, 3), g.index(1, 2))
    return base.replace(
        events=events,
        patrols=(route, (g.index(4, 4),)),
        threat_speed=0.25,
        n_uavs=3,
        time_limit=None,
        name="rich",
    )


@pytest.mark.parametrize("name", ["paper", "random-areas", "tiny", "rich"])
def test_scenarios__save_load_round_trip(tmp_path, name):
    s = _rich_scenario() if name == "rich" else make_scenario(name)
    path = tmp_path / f"{name}.npz"
    save_scenario(s, path)
    back = load_scenario(path)
    assert scenarios_equal(s, back)
    assert back.risk.model == s.risk.model
    if name == "rich":
        assert (
            back.events[1].risk.model is None
            and back.events[0].step == 5
            and back.events[1].cell is not None
        )
    # The file is an ordinary npz with a JSON header (the documented format).
    with np.load(path, allow_pickle=False) as npz:
        header = json.loads(str(npz["header"]))
        assert header["format"] == FORMAT_NAME and header["version"] == FORMAT_VERSION
        assert npz["risk0_p_occupied"].shape == (s.grid.n_cells,)


def test_scenarios__save_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "s.npz"
    save_scenario(tiny(), path)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError, match="disk full"):
        save_scenario(paper_section8(), path)
    assert path.read_bytes() == before  # the old file is intact
    assert sorted(os.listdir(tmp_path)) == ["s.npz"]  # no temporary file left
    with pytest.raises(OSError):
        save_scenario(paper_section8(), tmp_path / "new.npz")
    assert not (tmp_path / "new.npz").exists()


def test_scenarios__save_rejects_non_scenario(tmp_path):
    with pytest.raises(ScenarioError, match="not a Scenario"):
        save_scenario("paper", tmp_path / "x.npz")


def _arrays(path) -> dict:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _rewrite(path, arrays: dict) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _with_header(arrays: dict, **changes) -> dict:
    header = json.loads(str(arrays["header"]))
    for key, value in changes.items():
        if value is _DROP:
            header.pop(key)
        else:
            header[key] = value
    return {**arrays, "header": np.array(json.dumps(header))}


_DROP = object()


@pytest.mark.parametrize(
    ("corrupt", "match"),
    [
        (lambda p, a: p.write_bytes(b"not a zip file at all"), "corrupt or not an npz"),
        (lambda p, a: p.write_bytes(p.read_bytes()[:200]), "corrupt or not an npz"),
        (lambda p, a: p.write_bytes(b""), "corrupt or not an npz"),
        (lambda p, a: _rewrite(p, {k: v for k, v in a.items() if k != "header"}), "no 'header'"),
        (lambda p, a: _rewrite(p, {**a, "header": np.array("{not json")}), "not valid JSON"),
        (lambda p, a: _rewrite(p, {**a, "header": np.array("[1, 2]")}), "not a JSON object"),
        (lambda p, a: _rewrite(p, {**a, "header": np.array(["a", "b"])}), "single JSON string"),
        (lambda p, a: _rewrite(p, {**a, "header": np.array(3)}), "single JSON string"),
        (lambda p, a: _rewrite(p, _with_header(a, format="other")), "format is 'other'"),
        (lambda p, a: _rewrite(p, _with_header(a, version=2)), "version 2 is not supported"),
        (lambda p, a: _rewrite(p, _with_header(a, version=_DROP)), "version None"),
        (
            lambda p, a: _rewrite(p, _with_header(a, target=_DROP)),
            r"lacks the key\(s\) \['target'\]",
        ),
        (lambda p, a: _rewrite(p, _with_header(a, n_maps=3)), "'risk1_p_occupied' is missing"),
        (lambda p, a: _rewrite(p, _with_header(a, n_maps=0)), "n_maps=0"),
        (lambda p, a: _rewrite(p, _with_header(a, grid={"kind": "tri"})), "bad grid spec"),
        (
            lambda p, a: _rewrite(
                p, _with_header(a, grid={"kind": "square", "rows": 6, "cols": 7})
            ),
            r"shape \(35,\), expected \(42,\)",
        ),
        (lambda p, a: _rewrite(p, _with_header(a, origin=[9, 9])), "inconsistent scenario.*origin"),
        (lambda p, a: _rewrite(p, _with_header(a, origin=[1])), r"origin=\[1\]"),
        (lambda p, a: _rewrite(p, _with_header(a, n_uavs=0)), "n_uavs=0"),
        (lambda p, a: _rewrite(p, _with_header(a, patrols=[[0, 20]])), "not adjacent"),
        (
            lambda p, a: _rewrite(
                p, _with_header(a, events=[{"step": 1, "uav": 0, "cell": None, "risk": 4}])
            ),
            "refers to map 4",
        ),
        (lambda p, a: _rewrite(p, _with_header(a, events=[{"step": 1}])), "needs the keys"),
        (lambda p, a: _rewrite(p, _with_header(a, events="none")), "must be lists"),
        (
            lambda p, a: _rewrite(
                p, {k: v for k, v in a.items() if k != "risk0_p_kill_given_detect"}
            ),
            "'risk0_p_kill_given_detect' is missing",
        ),
        (
            lambda p, a: _rewrite(p, {**a, "risk0_p_occupied": a["risk0_p_occupied"][:-1]}),
            r"shape \(34,\)",
        ),
        (
            lambda p, a: _rewrite(
                p, {**a, "risk0_p_occupied": a["risk0_p_occupied"].reshape(5, 7)}
            ),
            r"shape \(5, 7\)",
        ),
        (
            lambda p, a: _rewrite(p, {**a, "risk0_p_occupied": np.full(35, np.nan)}),
            "invalid probabilities.*nan",
        ),
        (
            lambda p, a: _rewrite(p, {**a, "risk0_p_occupied": np.full(35, 1.5)}),
            "invalid probabilities.*1.5",
        ),
        (
            lambda p, a: _rewrite(p, {**a, "risk0_p_occupied": np.ones(35, dtype=np.int64)}),
            "dtype int64",
        ),
    ],
)
def test_scenarios__load_rejects_corrupt_files(tmp_path, corrupt, match):
    path = tmp_path / "bad.npz"
    save_scenario(tiny(), path)
    corrupt(path, _arrays(path))
    with pytest.raises(ScenarioFileError, match=match) as err:
        load_scenario(path)
    assert str(path) in str(err.value)  # the message names the file
    assert isinstance(err.value, ValueError)


def test_scenarios__load_missing_file_and_corrupt_member(tmp_path):
    with pytest.raises(ScenarioFileError, match="no such file"):
        load_scenario(tmp_path / "nope.npz")
    with pytest.raises(ScenarioFileError, match="no such file"):
        load_scenario(tmp_path)  # a directory is not a scenario file
    # A zip whose member is not a valid .npy array.
    path = tmp_path / "member.npz"
    save_scenario(tiny(), path)
    arrays = _arrays(path)
    with zipfile.ZipFile(path, "w") as zf:
        for k in arrays:
            zf.writestr(
                f"{k}.npy", b"garbage" if k == "risk0_p_occupied" else _npy_bytes(arrays[k])
            )
    with pytest.raises(ScenarioFileError, match="corrupt"):
        load_scenario(path)


def _npy_bytes(arr) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()
