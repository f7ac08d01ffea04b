"""Tests of uavthreat_env.scenarios.files: the scenario file format (save, load, corrupt files)."""

from __future__ import annotations

import json
import os
import zipfile

import numpy as np
import pytest

from uavthreat_env import MapEvent, RiskMap, Scenario, ScenarioError
from uavthreat_env.scenarios import (
    FORMAT_NAME,
    FORMAT_VERSION,
    ScenarioFileError,
    load_scenario,
    make_scenario,
    paper_section8,
    random_areas,
    save_scenario,
    tiny,
)

from .scenario_cases import scenarios_equal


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
