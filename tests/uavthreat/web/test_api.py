"""The JSON API of ``uavthreat serve``: info, load, save, upload, download, Eq. 1 and the command;
bad input gets a 4xx naming the problem, never a 500."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from planners.team.strategies import STRATEGIES
from uavthreat_env import occupancy_posterior
from uavthreat_env.scenarios import load_scenario, make_scenario, save_scenario

from .helpers import BYTES, JSON, assert_refused, mission_of


# ------------------------------------------------------------------------------ info, load
def test_info__lists_scenarios_limits_and_the_paper_mission(client):
    info = client.get("/api/info").json()
    assert "paper" in info["scenarios"] and "paper-dynamic" in info["scenarios"]
    assert info["strategies"] == [*STRATEGIES, "all"]
    assert info["limits"]["max_side"] == 500
    sc = make_scenario("paper")
    assert info["mission"]["p_kill"] == sc.risk.p_kill.tolist()
    assert info["mission"]["origin"] == [29, 29] and info["mission"]["target"] == [2, 4]


def test_page_and_static_files_are_served(client):
    page = client.get("/")
    assert page.status_code == 200 and "/static/app.js" in page.text
    for name in ("app.js", "style.css"):
        assert client.get(f"/static/{name}").status_code == 200
    assert "https://" not in page.text and "http://" not in page.text  # nothing from a CDN


def test_load__named_scenario_with_parameters(client):
    res = client.post(
        "/api/load", json={"scenario": "random-areas", "params": {"rows": 12, "cols": 9, "seed": 4}}
    )
    assert res.status_code == 200, res.text
    sc = make_scenario("random-areas", rows=12, cols=9, seed=4)
    m = res.json()["mission"]
    assert m["grid"] == sc.grid.spec() and m["p_kill"] == sc.risk.p_kill.tolist()
    assert m["source"] == {"scenario": "random-areas", "params": {"rows": 12, "cols": 9, "seed": 4}}


def test_load__hex_and_dynamic_scenarios_report_their_extras(client):
    res = client.post("/api/load", json={"scenario": "random-areas", "params": {"grid": "hex"}})
    assert res.json()["mission"]["grid"]["kind"] == "hex"
    res = client.post("/api/load", json={"scenario": "paper-dynamic"}).json()
    assert res["events"] == 1


@pytest.mark.parametrize(
    ("body", "status", "words"),
    [
        ({"scenario": "nope"}, 400, "scenario='nope' is unknown"),
        ({"scenario": "random-areas", "params": {"rows": 501}}, 400, "rows=501"),
        ({"scenario": "random-areas", "params": {"rows": 2.5}}, 400, "rows=2.5"),
        ({"scenario": "random-areas", "params": {"k": 10**9}}, 400, "k="),
        # k areas are k passes over the map: bounded work per load
        (
            {"scenario": "random-areas", "params": {"rows": 500, "cols": 500, "k": 1000}},
            400,
            "k=1000 threat areas on a 500x500 map",
        ),
        ({"scenario": "random-areas", "params": {"rows": 500, "k": 1000}}, 400, "k <= 666"),
        ({"scenario": "random-areas", "params": {"seed": "x"}}, 400, ""),
        ({"scenario": "random-areas", "params": {"colour": 1}}, 400, "colour"),
        ({"scenario": "paper", "params": [1, 2]}, 400, "params"),
        ({"file": "missing.npz"}, 404, "not a file"),
        ({"file": "../x.npz"}, 403, ".."),
        ({"file": "/etc/passwd.npz"}, 403, "outside"),
        ({"file": "notes.txt"}, 400, ".npz"),
        ({}, 400, "scenario"),
    ],
)
def test_load__bad_input_is_refused(client, body, status, words):
    assert_refused(client.post("/api/load", json=body), status, words)


def test_load__many_areas_on_a_small_map_are_still_painted(client):
    res = client.post(
        "/api/load",
        json={"scenario": "random-areas", "params": {"rows": 20, "cols": 20, "k": 1000}},
    )
    assert res.status_code == 200, res.text
    assert max(res.json()["mission"]["p_kill"]) > 0


def test_load__refuses_a_symlink_leading_out(client, root, tmp_path):
    outside = tmp_path / "outside.npz"
    save_scenario(make_scenario("tiny"), outside)
    (root / "link.npz").symlink_to(outside)
    assert_refused(client.post("/api/load", json={"file": "link.npz"}), 403, "outside")


def test_body__not_json_not_an_object_or_too_large(client, monkeypatch):
    assert_refused(client.post("/api/plan", content=b"{nope", headers=JSON), 400, "not JSON")
    assert_refused(client.post("/api/plan", json=[1, 2]), 400, "not an object")
    import uavthreat.web.bodies as bodies

    monkeypatch.setattr(bodies, "MAX_JSON_BODY", 1000)
    assert_refused(client.post("/api/plan", json={"mission": mission_of()}), 413, "limit")


def test_body__json_is_refused_above_its_limit_before_it_is_parsed(client, monkeypatch):
    import uavthreat.web.app as web_app
    from uavthreat.web.bodies import MAX_BODY, MAX_JSON_BODY

    # parsing builds about 11x the body in objects: a JSON body is held well below uploads'
    assert MAX_JSON_BODY <= MAX_BODY // 4
    parsed = []
    monkeypatch.setattr(web_app, "parse_json", lambda raw: parsed.append(1))
    big = b'{"mission": {"p_kill": [' + b"0.1," * (MAX_JSON_BODY // 4) + b"0]}}"
    assert_refused(client.post("/api/plan", content=big, headers=JSON), 413, str(MAX_JSON_BODY))
    assert not parsed
    # the largest legal mission fits: 500x500 cells of P(S) at full precision
    p = np.random.default_rng(0).uniform(1e-300, 1e-5, 500 * 500)
    mission = {**mission_of("tiny"), "grid": {"kind": "square", "rows": 500, "cols": 500}}
    assert len(json.dumps({"mission": {**mission, "p_kill": p.tolist()}})) < MAX_JSON_BODY
    # an upload's bytes keep the larger limit: a bad file, not a body too large
    res = client.post("/api/upload", content=b"x" * (MAX_JSON_BODY + 1), headers=BYTES)
    assert res.status_code == 400, res.text


@pytest.mark.parametrize(
    ("name", "plain", "utf8"),
    [
        ("任务", "mission.npz", "%E4%BB%BB%E5%8A%A1.npz"),
        ("café 2", "caf__2.npz", "caf%C3%A9_2.npz"),
        ('a"b/c', "a_b_c.npz", "a_b_c.npz"),
        ("paper", "paper.npz", "paper.npz"),
    ],
)
def test_download__any_mission_name_gives_a_file_name(client, tmp_path, name, plain, utf8):
    got = client.post("/api/download", json={"mission": {**mission_of("tiny"), "name": name}})
    assert got.status_code == 200, got.text
    header = got.headers["content-disposition"]
    assert header == f"attachment; filename=\"{plain}\"; filename*=UTF-8''{utf8}"
    (tmp_path / "m.npz").write_bytes(got.content)
    assert load_scenario(tmp_path / "m.npz").name == name


# ------------------------------------------------------------------------------ save, upload
def test_save_and_load__round_trip_of_an_edited_map(client, root):
    m = mission_of("paper")
    p = np.array(m["p_kill"])
    p[100:140] = 0.75
    m["p_kill"] = p.tolist()
    res = client.post("/api/save", json={"mission": m, "path": "maps/edited.npz", "n_uavs": 3})
    assert res.status_code == 200, res.text
    assert res.json()["path"] == os.path.join("maps", "edited.npz")
    sc = load_scenario(root / "maps" / "edited.npz")
    np.testing.assert_array_equal(sc.risk.p_kill, p)
    assert sc.origin == (29, 29) and sc.target == (2, 4) and sc.n_uavs == 3
    back = client.post("/api/load", json={"file": "maps/edited.npz"}).json()["mission"]
    assert back["p_kill"] == p.tolist()


def test_save__keeps_the_events_of_the_source_scenario(client, root):
    m = mission_of("paper-dynamic")
    assert client.post("/api/save", json={"mission": m, "path": "dyn.npz"}).status_code == 200
    sc, ref = load_scenario(root / "dyn.npz"), make_scenario("paper-dynamic")
    assert len(sc.events) == 1 and sc.events[0].step == ref.events[0].step
    np.testing.assert_array_equal(sc.events[0].risk.p_kill, ref.events[0].risk.p_kill)


@pytest.mark.parametrize(
    ("path", "status", "words"),
    [
        ("../escape.npz", 403, ".."),
        ("maps/../../escape.npz", 403, ".."),
        ("/tmp/escape.npz", 403, "outside"),
        ("mission.txt", 400, ".npz"),
        ("", 400, "path"),
        (7, 400, "path"),
    ],
)
def test_save__never_writes_outside_the_root(client, root, path, status, words):
    assert_refused(
        client.post("/api/save", json={"mission": mission_of(), "path": path}), status, words
    )
    assert not list(root.rglob("*.npz"))


def test_save__refuses_a_symlinked_directory_leading_out(client, root, tmp_path):
    out = tmp_path / "elsewhere"
    out.mkdir()
    (root / "out").symlink_to(out, target_is_directory=True)
    res = client.post("/api/save", json={"mission": mission_of(), "path": "out/x.npz"})
    assert_refused(res, 403, "outside")
    assert not list(out.iterdir())


def test_upload_and_download(client, tmp_path):
    path = tmp_path / "tiny.npz"
    save_scenario(make_scenario("tiny"), path)
    res = client.post("/api/upload", content=path.read_bytes(), headers=BYTES)
    assert res.status_code == 200, res.text
    m = res.json()["mission"]
    assert m["p_kill"] == make_scenario("tiny").risk.p_kill.tolist()
    got = client.post("/api/download", json={"mission": m})
    assert got.status_code == 200
    back = tmp_path / "back.npz"
    back.write_bytes(got.content)
    np.testing.assert_array_equal(
        load_scenario(back).risk.p_kill, make_scenario("tiny").risk.p_kill
    )
    assert_refused(client.post("/api/upload", content=b"not a zip", headers=BYTES), 400, "corrupt")
    assert_refused(client.post("/api/upload", content=b"", headers=BYTES), 400, "empty")


# ------------------------------------------------------------------------------ Eq. 1
def test_fuse__is_eq1_occupancy_posterior(client):
    res = client.post(
        "/api/fuse", json={"readings": [0.8, 0.7, 0.4], "prior": 0.3, "lethality": 0.9}
    )
    assert res.status_code == 200
    post = float(occupancy_posterior([[0.8], [0.7], [0.4]], 0.3)[0])
    assert res.json()["p_occupied"] == pytest.approx(post, abs=1e-15)
    assert res.json()["p_kill"] == pytest.approx(0.9 * post, abs=1e-15)
    assert_refused(client.post("/api/fuse", json={"readings": [0.5], "prior": 0.0}), 400, "prior")
    assert_refused(client.post("/api/fuse", json={"readings": [1.5]}), 400, "readings")
    assert_refused(client.post("/api/fuse", json={"readings": "x"}), 400, "readings")


# ------------------------------------------------------------------------------ the command
def test_serve_command__binds_localhost_prints_the_url_and_serves(tmp_path: Path):
    import subprocess
    import sys
    import urllib.request

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uavthreat",
            "serve",
            "--port",
            "0",
            "--scenario",
            "tiny",
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("uavthreat serve: http://127.0.0.1:"), line + proc.stderr.read()
        url = line.split()[2]
        with urllib.request.urlopen(url + "api/info", timeout=30) as r:
            info = json.loads(r.read())
        assert info["mission"]["name"] == "tiny" and info["root"] == str(tmp_path.resolve())
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_serve_command__bad_port_is_a_usage_error(capsys):
    from uavthreat.cli.parser import main

    assert main(["serve", "--port", "70000"]) == 2
    assert "--port 70000" in capsys.readouterr().err


# ------------------------------------------------------------------------------ bounds
@pytest.mark.parametrize("endpoint", ["save", "download"])
@pytest.mark.parametrize("n_uavs", [10**12, 0, 9, 2.5, True, "3"])
def test_save_and_download__n_uavs_is_bounded_by_the_page_limit(client, root, endpoint, n_uavs):
    body = {"mission": mission_of("tiny"), "path": "big.npz", "n_uavs": n_uavs}
    assert_refused(client.post(f"/api/{endpoint}", json=body), 400, "n_uavs")
    assert not (root / "big.npz").exists()


def test_load__says_whether_the_team_size_came_from_the_analyst(client, root):
    paper = client.post("/api/load", json={"scenario": "paper"}).json()
    assert paper["n_uavs"] == 1 and paper["n_uavs_source"] == "default"
    asked = client.post("/api/load", json={"scenario": "paper", "params": {"n_uavs": 3}}).json()
    assert asked["n_uavs"] == 3 and asked["n_uavs_source"] == "params"
    save_scenario(make_scenario("paper", n_uavs=5), root / "five.npz")
    got = client.post("/api/load", json={"file": "five.npz"}).json()
    assert got["n_uavs"] == 5 and got["n_uavs_source"] == "file"


def test_load_and_upload__a_file_with_a_team_above_the_limit_is_refused(client, root):
    save_scenario(make_scenario("tiny", n_uavs=9), root / "nine.npz")
    res = client.post("/api/load", json={"file": "nine.npz"})
    assert_refused(res, 400, "file 'nine.npz' n_uavs=9 is out of range")
    assert "at most 8 UAVs" in res.json()["error"]
    res = client.post("/api/upload", content=(root / "nine.npz").read_bytes(), headers=BYTES)
    assert_refused(res, 400, "the uploaded file n_uavs=9")
    save_scenario(make_scenario("tiny", n_uavs=8), root / "eight.npz")
    assert client.post("/api/load", json={"file": "eight.npz"}).json()["n_uavs"] == 8


def _huge_file(path: Path, side: int = 2048) -> int:
    """A scenario file of a ``side`` x ``side`` map of zeros: small compressed, huge inflated."""
    save_scenario(make_scenario("random-areas", rows=side, cols=side, k=0), path)
    return path.stat().st_size


def test_upload__a_huge_declared_map_is_refused_before_decompression(client, tmp_path):
    import tracemalloc

    path = tmp_path / "huge.npz"
    size = _huge_file(path)
    assert size < 2_000_000  # a few hundred kB that would inflate to 4 x 32 MB
    tracemalloc.start()
    try:
        res = client.post("/api/upload", content=path.read_bytes(), headers=BYTES)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert_refused(res, 413, "4194304 cells")
    assert "500x500" in res.json()["error"] and "tmp" not in res.json()["error"]
    assert peak < 6 * size + 20_000_000, peak  # the body and its copies, never the maps


def test_load__a_huge_file_in_the_directory_is_refused_before_decompression(client, root):
    _huge_file(root / "huge.npz")
    res = client.post("/api/load", json={"file": "huge.npz"})
    assert_refused(res, 413, "'huge.npz' declares a map of 4194304 cells")
    assert str(root) not in res.json()["error"]


def test_upload__a_corrupt_file_is_named_as_the_upload_never_by_a_temporary_path(client):
    res = client.post("/api/upload", content=b"PK\x03\x04 truncated", headers=BYTES)
    assert_refused(res, 400, "the uploaded file")
    assert "/tmp" not in res.json()["error"] and "upload.npz" not in res.json()["error"]
