"""Bad input of the JSON API that used to get an answer for something else: paths that are not
the mission's flight, misspelt keys that left the defaults in force, a replay of a map whose
target is cut off, and the raw OS text of a failed save. Each gets a 400 naming the field."""

from __future__ import annotations

import pytest

from .helpers import assert_refused, mission_of, wait_job

# tiny: origin (0, 0) = cell 0, target (0, 6) = cell 6; the direct route is cells 0..6
DIRECT = [0, 1, 2, 3, 4, 5, 6]


# ------------------------------------------------------------------------------ evaluate
@pytest.mark.parametrize(
    ("paths", "words"),
    [
        ([[0, 1, 2]], "paths[0] runs from cell 0 to 2"),
        ([[1, 2, 3, 4, 5, 6]], "paths[0] runs from cell 1 to 6"),
        ([DIRECT, [0, 1, 2]], "paths[1] runs from cell 0 to 2"),
        ([DIRECT + [5, 6]], "paths[0] enters the target 6 before its last cell"),
    ],
)
@pytest.mark.parametrize("with_mc", [False, True])
def test_evaluate__a_path_that_is_not_the_missions_flight_is_refused(client, paths, words, with_mc):
    body = {"mission": mission_of("tiny"), "paths": paths}
    if with_mc:
        body["monte_carlo"] = {"episodes": 100, "seed": 0}
    res = client.post("/api/evaluate", json=body)
    assert_refused(res, 400, words)
    if "runs from" in words:
        assert "origin 0" in res.json()["error"] and "target 6" in res.json()["error"]


def test_evaluate__the_missions_own_paths_still_get_numbers(client):
    res = client.post("/api/evaluate", json={"mission": mission_of("tiny"), "paths": [DIRECT]})
    assert res.status_code == 200, res.text


# ------------------------------------------------------------------------------ unknown keys
TEAM_KEYS = "n_uavs, c, penalty, strategy, k, r_min"


@pytest.mark.parametrize(
    ("endpoint", "extra", "words"),
    [
        (
            "plan",
            {"team": {"n_uav": 3}},
            f"team.n_uav: unknown key of team: its keys are {TEAM_KEYS}",
        ),
        ("plan", {"team": {"n_uavs": 3, "strateg": "disjoint"}}, "team.strateg"),
        ("plan", {"tema": {"n_uavs": 3}}, "tema: unknown key of the request"),
        ("montecarlo", {"team": {"n_uav": 3}}, "team.n_uav"),
        ("export", {"team": {"n_uav": 3}}, "team.n_uav"),
        (
            "evaluate",
            {"paths": [DIRECT], "monte_carlo": {"episode": 500, "sed": 3}},
            "monte_carlo.episode, monte_carlo.sed",
        ),
        (
            "montecarlo",
            {"monte_carlo": {"episode": 500}},
            "its keys are episodes, seed, chunk_size",
        ),
        ("simulate", {"pilot": {"kind": "reference", "stratgy": "disjoint"}}, "pilot.stratgy"),
        (
            "simulate",
            {"pilot": {"kind": "model", "model": "m.zip", "strategy": "same"}},
            "pilot.strategy: unknown key of pilot: its keys are kind, model",
        ),
        ("simulate", {"n_uav": 2}, "n_uav: unknown key of the request"),
        ("evaluate", {"paths": [DIRECT], "montecarlo": {}}, "montecarlo"),
        ("save", {"path": "a.npz", "n_uav": 2}, "n_uav"),
        ("download", {"n_uav": 2}, "n_uav"),
        ("export", {"sed": 2}, "sed"),
    ],
)
def test_unknown_keys_are_refused_and_the_known_ones_listed(client, root, endpoint, extra, words):
    body = {"mission": mission_of("tiny"), **extra}
    assert_refused(client.post(f"/api/{endpoint}", json=body), 400, words)
    assert not list(root.iterdir())  # nothing saved


@pytest.mark.parametrize(
    ("endpoint", "body", "words"),
    [
        ("load", {"scenario": "tiny", "param": {"n_uavs": 2}}, "param: unknown key"),
        ("fuse", {"readings": [0.5], "prio": 0.2}, "prio: unknown key"),
    ],
)
def test_unknown_keys_of_bodies_without_a_mission(client, endpoint, body, words):
    assert_refused(client.post(f"/api/{endpoint}", json=body), 400, words)


def test_unknown_keys_of_the_mission_and_its_parts(client):
    m = mission_of("tiny")
    for key, words in (
        ("orgin", "mission.orgin: unknown key of mission"),
        ("source", "mission.source.scenrio"),
    ):
        bad = {**m, key: {"scenrio": "tiny"} if key == "source" else [0, 0]}
        assert_refused(client.post("/api/plan", json={"mission": bad}), 400, words)
    base = client.post("/api/plan", json={"mission": m}).json()["p_kill_hash"]
    edit = {k: v for k, v in m.items() if k != "p_kill"}
    edit["p_kill_base"] = base
    edit["p_kill_changes"] = {"cells": [3], "values": [0.5], "value": [0.7]}
    res = client.post("/api/plan", json={"mission": edit})
    assert_refused(res, 400, "mission.p_kill_changes.value")


def test_the_pages_own_requests_pass(client):
    """The keys the page's JavaScript sends (uavthreat/web/static/app.js) are all known."""
    m = mission_of("tiny")
    team = {"n_uavs": 2, "c": 0.0, "penalty": None, "k": 1, "r_min": None, "strategy": "all"}
    assert (
        client.post("/api/plan", json={"mission": m, "team": team, "background": False}).status_code
        == 200
    )
    pilot = {"kind": "reference", "strategy": "same", "penalty": 1, "c": 0}
    body = {
        "mission": m,
        "n_uavs": 2,
        "seed": 0,
        "pilot": pilot,
        "report_every": 3,
        "threat_speed": 0,
    }
    assert client.post("/api/simulate", json=body).status_code == 200
    mc = {"mission": m, "team": team, "monte_carlo": {"episodes": 100, "seed": 0}}
    assert (
        wait_job(client, client.post("/api/montecarlo", json=mc).json()["job"])["status"] == "done"
    )
    assert (
        client.post("/api/fuse", json={"readings": [0.5], "prior": 0.5, "lethality": 1}).status_code
        == 200
    )


def test_simulate__a_pilot_k_above_the_team_is_refused(client):
    pilot = {"kind": "reference", "strategy": "optimize", "k": 5}
    body = {"mission": mission_of("tiny"), "n_uavs": 2, "pilot": pilot}
    assert_refused(client.post("/api/simulate", json=body), 400, "pilot k=5")
    assert "n_uavs=2" in client.post("/api/simulate", json=body).json()["error"]


def test_simulate__a_pilot_k_without_optimize_is_refused(client):
    pilot = {"kind": "reference", "strategy": "same", "k": 2}
    body = {"mission": mission_of("tiny"), "n_uavs": 2, "pilot": pilot}
    assert_refused(client.post("/api/simulate", json=body), 400, "'optimize' only")


# ------------------------------------------------------------------------------ simulate
def _cut_off() -> dict:
    m = mission_of("tiny")
    m["p_kill"] = [1.0] * len(m["p_kill"])
    m["p_kill"][0] = m["p_kill"][6] = 0.0
    return m


def test_simulate__a_target_cut_off_by_impassable_cells_gets_the_plans_400(client):
    m = _cut_off()
    plan = client.post("/api/plan", json={"mission": m}).json()["plans"]["sequential-penalty"]
    assert "P(S) = 1" in plan["error"]
    res = client.post("/api/simulate", json={"mission": m, "seed": 0})
    assert_refused(res, 400, "no path")
    assert res.json()["error"] == plan["error"]
    job = client.post("/api/simulate", json={"mission": m, "background": True}).json()
    state = wait_job(client, job["job"])
    assert state["status"] == "error" and state["error"] == plan["error"]


# ------------------------------------------------------------------------------ save
def test_save__a_file_in_the_way_is_a_400_naming_path(client, root):
    (root / "notes.txt").write_text("x")
    for path in ("notes.txt/a.npz", "notes.txt/sub/a.npz"):
        res = client.post("/api/save", json={"mission": mission_of("tiny"), "path": path})
        assert_refused(res, 400, f"path {path!r} cannot be written")
        msg = res.json()["error"]
        assert "Errno" not in msg and "not a directory: choose another directory" in msg
    assert sorted(p.name for p in root.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("path", ["a" * 300 + ".npz", "sub/deeper/" + "b" * 252 + ".npz"])
def test_save__a_name_too_long_is_a_400_without_the_temporary_name(client, root, path):
    res = client.post("/api/save", json={"mission": mission_of("tiny"), "path": path})
    assert_refused(res, 400, "too long: give a shorter file name")
    msg = res.json()["error"]
    assert "Errno" not in msg and "/." not in msg and "'." not in msg and ".tmp" not in msg
    assert not list(root.iterdir())  # no directory left behind by the failed save


def test_save__a_save_into_new_directories_still_makes_them(client, root):
    res = client.post("/api/save", json={"mission": mission_of("tiny"), "path": "a/b/m.npz"})
    assert res.status_code == 200, res.text
    assert (root / "a" / "b" / "m.npz").is_file()


# ------------------------------------------------------------- answers for another mission
@pytest.mark.parametrize(
    ("source", "status", "words"),
    [
        ({"scenario": "nope"}, 400, "scenario='nope' is unknown"),
        ({"scenario": "tiny", "params": {"zzz": 1}}, 400, "zzz"),
        ({"file": "nope.npz"}, 404, "nope.npz"),
        ({"file": "/etc/passwd"}, 403, ""),
    ],
)
def test_simulate__a_source_that_cannot_be_rebuilt_is_refused(client, source, status, words):
    """The replay had flown the map alone, without the scenario's events, and answered 200."""
    mission = {**mission_of("tiny"), "source": source}
    res = client.post("/api/simulate", json={"mission": mission, "n_uavs": 1, "max_steps": 20})
    assert_refused(res, status, words)


def test_requests__a_key_given_twice_is_refused(client):
    """json keeps the last of two values of one key: an answer for one of them, in silence."""
    import json

    body = json.dumps({"mission": mission_of("tiny"), "team": {"n_uavs": 2}})
    body = body.replace('"n_uavs": 2', '"n_uavs": 2, "n_uavs": 3')
    res = client.post("/api/plan", content=body, headers={"content-type": "application/json"})
    assert_refused(res, 400, "gives the key 'n_uavs' twice")


def test_mission__a_cell_changed_twice_is_refused(client):
    mission = mission_of("tiny")
    plan = client.post("/api/plan", json={"mission": mission}).json()
    edited = {k: v for k, v in mission.items() if k != "p_kill"}
    edited["p_kill_base"] = plan["p_kill_hash"]
    edited["p_kill_changes"] = {"cells": [5, 5], "values": [0.1, 0.9]}
    assert_refused(client.post("/api/plan", json={"mission": edited}), 400, "names cell 5 twice")


def test_load__a_seed_the_page_cannot_keep_is_refused(client):
    body = {"scenario": "random-areas", "params": {"seed": 2**60}}
    assert_refused(client.post("/api/load", json=body), 400, "below 2**53")
