"""The JSON API of ``uavthreat serve``: every endpoint, its numbers against the library, and bad
input (a 4xx naming the problem, never a 500)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uavthreat_env
from baselines import ReferencePolicy
from planners import refine_path
from planners.strategies import STRATEGIES, team_paths
from uavthreat_env import RiskMap, SquareGrid, occupancy_posterior
from uavthreat_env.evaluation import exact_outcome, monte_carlo
from uavthreat_env.scenarios import load_scenario, make_scenario, save_scenario

MODELS = ("latent", "independent")


def mission_of(name: str = "paper", **params) -> dict:
    sc = make_scenario(name, **params)
    return {
        "name": sc.name,
        "grid": sc.grid.spec(),
        "p_kill": sc.risk.p_kill.tolist(),
        "origin": list(sc.origin),
        "target": list(sc.target),
        "model": sc.risk.model,
        "source": {"scenario": name, "params": params},
    }


def assert_refused(res, status: int = 400, words: str = "") -> None:
    assert res.status_code == status, (res.status_code, res.text)
    msg = res.json()["error"]
    assert msg and words.lower() in msg.lower(), msg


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


def test_load__refuses_a_symlink_leading_out(client, root, tmp_path):
    outside = tmp_path / "outside.npz"
    save_scenario(make_scenario("tiny"), outside)
    (root / "link.npz").symlink_to(outside)
    assert_refused(client.post("/api/load", json={"file": "link.npz"}), 403, "outside")


def test_body__not_json_not_an_object_or_too_large(client, monkeypatch):
    assert_refused(client.post("/api/plan", content=b"{nope"), 400, "not JSON")
    assert_refused(client.post("/api/plan", json=[1, 2]), 400, "not an object")
    import baselines.web.app as web_app

    monkeypatch.setattr(web_app, "MAX_BODY", 1000)
    assert_refused(client.post("/api/plan", json={"mission": mission_of()}), 413, "limit")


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
    res = client.post("/api/upload", content=path.read_bytes())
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
    assert_refused(client.post("/api/upload", content=b"not a zip"), 400, "corrupt")
    assert_refused(client.post("/api/upload", content=b""), 400, "empty")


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


# ------------------------------------------------------------------------------ plans
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_plan__paths_and_numbers_equal_the_library(client, strategy):
    m = mission_of("paper")
    team = {"n_uavs": 3, "c": 0.1, "penalty": 0.5, "strategy": strategy, "k": 2, "r_min": None}
    res = client.post("/api/plan", json={"mission": m, "team": team})
    assert res.status_code == 200, res.text
    plan = res.json()["plans"][strategy]
    sc = make_scenario("paper")
    penalty = 0.5 if strategy == "sequential-penalty" else None
    paths = team_paths(sc.risk, sc.origin, sc.target, 3, strategy, c=0.1, penalty=penalty, k=2)
    assert plan["paths"] == [p.cells.tolist() for p in paths]
    for model in MODELS:
        risk = RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)
        want = exact_outcome(risk, paths)
        np.testing.assert_allclose(plan["exact"][model]["distribution"], want, rtol=0, atol=1e-15)
        for k in range(4):
            assert plan["exact"][model]["p_at_least"][str(k)] == pytest.approx(
                min(1.0, want[k:].sum()), abs=1e-15
            )
    assert plan["curves"] is None


def test_plan__all_strategies_side_by_side_and_refined_curves(client):
    m = mission_of("paper")
    res = client.post(
        "/api/plan", json={"mission": m, "team": {"n_uavs": 2, "strategy": "all", "r_min": 0.2}}
    )
    plans = res.json()["plans"]
    assert list(plans) == list(STRATEGIES)
    grid = make_scenario("paper").grid
    for plan in plans.values():
        for cells, curve in zip(plan["paths"], plan["curves"], strict=True):
            want = refine_path(grid, cells, 0.2, on_violation="flag")
            assert curve["feasible"] == want.feasible
            assert curve["length"] == pytest.approx(want.length)
            assert len(curve["segments"]) == len(want.segments)
            ends = []  # (start, end) of each piece, in order of travel
            for seg, ref in zip(curve["segments"], want.segments, strict=True):
                if "arc" in seg:
                    cx, cy, r, a0, a1, d = seg["arc"]
                    assert (cx, cy, r, a0, a1, d) == (
                        *ref.center,
                        ref.radius,
                        ref.start_angle,
                        ref.end_angle,
                        ref.direction,
                    )
                    ends.append(
                        (
                            (cx + r * np.cos(a0), cy + r * np.sin(a0)),
                            (cx + r * np.cos(a1), cy + r * np.sin(a1)),
                        )
                    )
                else:
                    ends.append((seg["line"][:2], seg["line"][2:]))
            np.testing.assert_allclose(ends[0][0], grid.centers[cells[0]], atol=1e-9)
            np.testing.assert_allclose(ends[-1][1], grid.centers[cells[-1]], atol=1e-9)
            for (_, end), (start, _) in zip(ends[:-1], ends[1:], strict=True):  # continuous
                np.testing.assert_allclose(end, start, atol=1e-9)


def test_plan__penalty_null_sweeps_and_hex_grids_plan(client):
    m = mission_of("random-areas", rows=15, cols=15, grid="hex", seed=2)
    res = client.post(
        "/api/plan", json={"mission": m, "team": {"n_uavs": 2, "penalty": None, "r_min": 0.2}}
    )
    assert res.status_code == 200, res.text
    sc = make_scenario("random-areas", rows=15, cols=15, grid="hex", seed=2)
    paths = team_paths(sc.risk, sc.origin, sc.target, 2, "sequential-penalty")
    assert res.json()["plans"]["sequential-penalty"]["paths"] == [p.cells.tolist() for p in paths]


def test_plan__no_path_is_reported_per_strategy(client):
    g = SquareGrid(5, 5)
    p = np.zeros((5, 5))
    p[:, 2] = 1.0  # an impassable wall
    m = {"grid": g.spec(), "p_kill": p.ravel().tolist(), "origin": [0, 0], "target": [0, 4]}
    res = client.post("/api/plan", json={"mission": m, "team": {"strategy": "all"}})
    assert res.status_code == 200
    plans = res.json()["plans"]
    assert list(plans) == list(STRATEGIES)
    for plan in plans.values():  # no paths, and the library's message naming the end points
        assert set(plan) == {"error"} and "origin (0, 0) and target (0, 4)" in plan[
            "error"
        ].replace("origin (0, 0) to target (0, 4)", "origin (0, 0) and target (0, 4)")


def _with(m: dict, **changes) -> dict:
    return {**m, **changes}


@pytest.mark.parametrize(
    ("change", "status", "words"),
    [
        ({"grid": {"kind": "square", "rows": 600, "cols": 10}}, 400, "rows=600"),
        ({"grid": {"kind": "cube", "rows": 3, "cols": 3}}, 400, "cube"),
        ({"grid": "square"}, 400, "grid"),
        ({"p_kill": [0.1] * 10}, 400, "900"),
        ({"p_kill": [2.0] * 900}, 400, "p_kill"),
        ({"p_kill": [float("nan")] * 900}, 400, "p_kill"),
        ({"p_kill": ["a"] * 900}, 400, "p_kill"),
        ({"origin": [2, 4]}, 400, "same cell"),
        ({"origin": [30, 0]}, 400, "origin row"),
        ({"origin": [1.5, 0]}, 400, "origin row"),
        ({"target": "here"}, 400, "target"),
        ({"model": "quantum"}, 400, "model"),
    ],
)
def test_plan__bad_mission_is_refused(client, change, status, words):
    m = _with(mission_of(), **change)
    body = json.dumps({"mission": m})  # NaN as the JSON extension 'NaN', as browsers never send
    assert_refused(client.post("/api/plan", content=body), status, words)


def test_plan__a_map_above_the_limit_is_refused(client):
    m = {
        "grid": {"kind": "square", "rows": 501, "cols": 501},
        "p_kill": [],
        "origin": [0, 0],
        "target": [1, 1],
    }
    assert_refused(client.post("/api/plan", json={"mission": m}), 400, "500")


@pytest.mark.parametrize(
    ("team", "words"),
    [
        ({"n_uavs": 0}, "n_uavs"),
        ({"n_uavs": 9}, "n_uavs"),
        ({"n_uavs": True}, "n_uavs"),
        ({"c": -1}, "c="),
        ({"penalty": "big"}, "penalty"),
        ({"strategy": "random"}, "strategy"),
        ({"n_uavs": 2, "k": 3}, "k="),
        ({"r_min": -0.1}, "r_min"),
        ("fast", "team"),
    ],
)
def test_plan__bad_team_is_refused(client, team, words):
    assert_refused(
        client.post("/api/plan", json={"mission": mission_of(), "team": team}), 400, words
    )


# ------------------------------------------------------------------------------ evaluate
def test_evaluate__exact_and_monte_carlo_equal_the_library(client):
    sc = make_scenario("paper")
    paths = team_paths(sc.risk, sc.origin, sc.target, 2, "disjoint")
    cells = [p.cells.tolist() for p in paths]
    body = {"mission": mission_of(), "paths": cells, "monte_carlo": {"episodes": 3000, "seed": 11}}
    res = client.post("/api/evaluate", json=body)
    assert res.status_code == 200, res.text
    out = res.json()
    for model in MODELS:
        risk = RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)
        np.testing.assert_allclose(
            out["exact"][model]["distribution"], exact_outcome(risk, cells), atol=1e-15
        )
        mc = monte_carlo(
            risk, cells, 3000, seed=11, chunk_size=out["monte_carlo"][model]["chunk_size"]
        )
        assert out["monte_carlo"][model] == json.loads(json.dumps(mc.to_dict()))
        assert out["monte_carlo"][model]["seed"] == 11


@pytest.mark.parametrize(
    ("paths", "words"),
    [
        ([], "paths"),
        ([[0, 1.5]], "paths[0] cell"),
        ([[0, 10**6]], "paths[0] cell"),
        ([[899, 0]], ""),  # not adjacent: the evaluator's message
        ("all", "paths"),
    ],
)
def test_evaluate__bad_paths_are_refused(client, paths, words):
    assert_refused(
        client.post("/api/evaluate", json={"mission": mission_of(), "paths": paths}), 400, words
    )


def test_evaluate__bad_monte_carlo_settings_are_refused(client):
    sc = make_scenario("paper")
    cells = [team_paths(sc.risk, sc.origin, sc.target, 1, "same")[0].cells.tolist()]
    for mc, words in (
        ({"episodes": 0}, "episodes"),
        ({"episodes": 10**9}, "episodes"),
        ({"seed": -1}, "seed"),
        (5, "monte_carlo"),
    ):
        body = {"mission": mission_of(), "paths": cells, "monte_carlo": mc}
        assert_refused(client.post("/api/evaluate", json=body), 400, words)


def test_montecarlo_job__progress_and_the_same_numbers_as_monte_carlo(client):
    body = {
        "mission": mission_of(),
        "team": {"n_uavs": 2, "strategy": "all"},
        "monte_carlo": {"episodes": 1500, "seed": 5},
    }
    job = client.post("/api/montecarlo", json=body).json()
    assert job["status"] == "running" and job["total"] == 2 * len(STRATEGIES)
    deadline = time.monotonic() + 120
    while True:
        state = client.get(f"/api/jobs/{job['job']}").json()
        assert 0 <= state["done"] <= state["total"]
        if state["status"] != "running" or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert state["status"] == "done", state
    assert state["done"] == state["total"]
    plans = client.post("/api/plan", json=body).json()["plans"]
    sc = make_scenario("paper")
    for strategy in STRATEGIES:
        for model in MODELS:
            risk = RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)
            got = state["result"][strategy][model]
            want = monte_carlo(
                risk, plans[strategy]["paths"], 1500, seed=5, chunk_size=got["chunk_size"]
            )
            assert got == json.loads(json.dumps(want.to_dict()))


def test_jobs__unknown_job_is_404(client):
    assert_refused(client.get("/api/jobs/nope"), 404, "unknown")


# ------------------------------------------------------------------------------ replay
def test_simulate__records_the_real_episode_of_the_reference_policy(client):
    m = mission_of("paper-dynamic")
    res = client.post("/api/simulate", json={"mission": m, "n_uavs": 2, "seed": 3})
    assert res.status_code == 200, res.text
    out = res.json()
    frames = out["frames"]
    # the same episode flown directly on the library
    env = uavthreat_env.parallel_env(scenario="paper-dynamic", n_uavs=2, show_truth=True)
    policy = ReferencePolicy()
    obs, _ = env.reset(seed=3)
    positions = [env.sim.position[0].tolist()]
    while env.agents:
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        obs, *_ = env.step(actions)
        positions.append(env.sim.position[0].tolist())
    assert [f["positions"] for f in frames] == positions
    assert out["summary"]["arrived"] == int(env.sim.arrived[0].sum())
    assert out["summary"]["replans"] == len(policy.replans) >= 1
    event_step = make_scenario("paper-dynamic").events[0].step
    changed = [f["t"] for f in frames if "belief" in f]
    assert changed == [0, event_step]  # the prior, then the report of the scripted event
    assert frames[event_step]["report"] is True
    assert "plans" in frames[event_step]  # the reference replanned on the new map
    np.testing.assert_allclose(
        frames[event_step]["belief"],
        make_scenario("paper-dynamic").events[0].risk.p_kill,
        atol=1e-6,
    )
    assert frames[-1]["active"] == [False, False]


def test_simulate__sensor_reports_and_moving_threats(client):
    m = mission_of("tiny")
    body = {"mission": m, "n_uavs": 1, "seed": 0, "report_every": 2, "threat_speed": 0.5}
    out = client.post("/api/simulate", json=body).json()
    assert sum("belief" in f for f in out["frames"]) >= 2
    assert any(f["report"] for f in out["frames"])


@pytest.mark.parametrize(
    ("extra", "status", "words"),
    [
        ({"pilot": {"kind": "oracle"}}, 400, "pilot kind"),
        ({"pilot": {"kind": "reference", "strategy": "optimize"}}, 400, "pilot strategy"),
        ({"pilot": {"kind": "model", "model": "runs/none/model.zip"}}, 404, "model"),
        ({"pilot": {"kind": "model", "model": "../model.zip"}}, 403, ".."),
        ({"pilot": {"kind": "model", "model": None}}, 400, "path"),
        ({"seed": -3}, 400, "seed"),
        ({"n_uavs": 100}, 400, "n_uavs"),
        ({"max_steps": 0}, 400, "max_steps"),
        ({"threat_speed": 2}, 400, "threat_speed"),
        ({"report_every": 0}, 400, "report_every"),
    ],
)
def test_simulate__bad_input_is_refused(client, extra, status, words):
    body = {"mission": mission_of("tiny"), **extra}
    assert_refused(client.post("/api/simulate", json=body), status, words)


def test_simulate__a_corrupt_model_file_is_a_clear_error(client, root):
    run = root / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(b"not a model")
    body = {"mission": mission_of("tiny"), "pilot": {"kind": "model", "model": "run/model.zip"}}
    assert_refused(client.post("/api/simulate", json=body), 400, "config.json")


# ------------------------------------------------------------------------------ export
def test_export__a_self_contained_report_with_the_numbers(client):
    body = {"mission": mission_of(), "team": {"n_uavs": 2, "strategy": "all"}, "seed": 42}
    res = client.post("/api/export", json=body)
    assert res.status_code == 200 and res.headers["content-type"].startswith("text/html")
    html = res.text
    assert html.count("data:image/png;base64,") == len(STRATEGIES)
    assert "http://" not in html and "https://" not in html and "<script" not in html
    sc = make_scenario("paper")
    paths = team_paths(sc.risk, sc.origin, sc.target, 2, "disjoint")
    for p in exact_outcome(sc.risk, paths):
        assert f"{p:.6f}" in html
    assert "<td>seed</td><td>42</td>" in html and "uavthreat version" in html


def test_export__bad_input_is_refused(client):
    assert_refused(client.post("/api/export", json={"team": {}}), 400, "mission")
    body = {"mission": mission_of(), "monte_carlo_result": [1]}
    assert_refused(client.post("/api/export", json=body), 400, "monte_carlo_result")


# ------------------------------------------------------------------------------ fuzzing
json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**12), 10**12)
    | st.floats(allow_nan=False)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)

_VALID = {
    "plan": {"mission": None, "team": {"n_uavs": 2, "strategy": "same"}},
    "evaluate": {"mission": None, "paths": [[0, 1]]},
    "simulate": {"mission": None, "n_uavs": 1, "seed": 0, "max_steps": 3},
    "save": {"mission": None, "path": "fuzz.npz"},
    "load": {"scenario": "tiny", "params": {}},
    "fuse": {"readings": [0.5], "prior": 0.5},
    "export": {"mission": None, "team": {"n_uavs": 1}},
}


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    endpoint=st.sampled_from(sorted(_VALID)),
    key=st.sampled_from(
        [
            "mission",
            "team",
            "paths",
            "n_uavs",
            "seed",
            "path",
            "scenario",
            "params",
            "readings",
            "prior",
            "pilot",
            "max_steps",
        ]
    ),
    value=json_values,
)
def test_fuzz__a_field_replaced_by_any_json_is_never_a_500(client, endpoint, key, value):
    body = dict(_VALID[endpoint])
    if "mission" in body:
        body["mission"] = _TINY
    body[key] = value
    res = client.post(f"/api/{endpoint}", content=json.dumps(body))  # inf as 'Infinity'

    assert res.status_code < 500, (endpoint, key, value, res.text)
    if res.status_code >= 400:
        assert res.json()["error"]


_TINY = mission_of("tiny")


# ------------------------------------------------------------------------------ the command
def test_serve_command__binds_localhost_prints_the_url_and_serves(tmp_path: Path):
    import subprocess
    import sys
    import urllib.request

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "baselines.cli", "serve", "--port", "0", "--scenario", "tiny"],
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
    from baselines.cli import main

    assert main(["serve", "--port", "70000"]) == 2
    assert "--port 70000" in capsys.readouterr().err


@pytest.mark.slow
def test_simulate__an_rl_model_trained_by_uavthreat_train_flies(client, root):
    from baselines.train import SB3Policy, TrainConfig, load_agent, train

    cfg = TrainConfig(
        scenario="tiny",
        timesteps=256,
        n_episodes=2,
        eval_every=256,
        eval_episodes=2,
        hyperparameters={"n_steps": 64, "batch_size": 64},
    )
    train(cfg, root / "run")
    body = {
        "mission": mission_of("tiny"),
        "n_uavs": 2,
        "seed": 4,
        "pilot": {"kind": "model", "model": "run/model.zip"},
    }
    res = client.post("/api/simulate", json=body)
    assert res.status_code == 200, res.text
    frames = res.json()["frames"]
    model, config = load_agent(root / "run" / "model.zip")
    kwargs = {**config.env_kwargs(), "n_uavs": 2}
    env = uavthreat_env.parallel_env(scenario="tiny", show_truth=True, **kwargs)
    policy = SB3Policy(model, deterministic=True, seed=4)
    obs, _ = env.reset(seed=4)
    positions = [env.sim.position[0].tolist()]
    while env.agents:
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        obs, *_ = env.step(actions)
        positions.append(env.sim.position[0].tolist())
    assert [f["positions"] for f in frames] == positions
    assert "plans" not in frames[0]  # an RL pilot has no plan to show
