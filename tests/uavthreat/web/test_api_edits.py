"""A mission's P(S) in its compact forms: base64 float64 bytes, or the cells an edit changed on a
map the server has seen. The plans are those of the whole map as a JSON list."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from .helpers import assert_refused, mission_of, wait_job

TEAM = {"n_uavs": 3, "c": 0.1, "penalty": 1.0, "r_min": 0.2}


def _b64(p) -> str:
    return base64.b64encode(np.asarray(p, dtype="<f8").tobytes()).decode()


def _without_p(m: dict) -> dict:
    return {k: v for k, v in m.items() if k != "p_kill"}


def test_p_kill_b64__is_the_same_map_bit_for_bit(client):
    m = mission_of("paper")
    p = np.array(m["p_kill"])
    p[200:260] = 1 / 3  # not a short decimal
    m["p_kill"] = p.tolist()
    listed = client.post("/api/plan", json={"mission": m, "team": TEAM}).json()
    packed = client.post(
        "/api/plan", json={"mission": {**_without_p(m), "p_kill_b64": _b64(p)}, "team": TEAM}
    ).json()
    assert packed["mission_hash"] == listed["mission_hash"]
    assert packed["p_kill_hash"] == listed["p_kill_hash"]
    assert packed["plans"] == listed["plans"] or all(
        packed["plans"][s]["paths"] == listed["plans"][s]["paths"] for s in listed["plans"]
    )


@pytest.mark.parametrize(
    "value",
    ["not base64!", _b64([0.5] * 10), 7, _b64([2.0] * 900), _b64([float("nan")] * 900)],
)
def test_p_kill_b64__bad_values_are_refused(client, value):
    m = {**_without_p(mission_of("paper")), "p_kill_b64": value}
    res = client.post("/api/plan", json={"mission": m})
    assert_refused(res, 400, "p_kill")


def test_p_kill_changes__an_edit_on_a_known_map(client):
    m = mission_of("paper")
    first = client.post("/api/plan", json={"mission": m, "team": TEAM}).json()
    cells, values = [100, 101, 131], [0.9, 0.95, 1.0]
    delta = {
        **_without_p(m),
        "p_kill_base": first["p_kill_hash"],
        "p_kill_changes": {"cells": cells, "values": values},
    }
    got = client.post("/api/plan", json={"mission": delta, "team": TEAM}).json()
    p = np.array(m["p_kill"])
    p[cells] = values
    want = client.post(
        "/api/plan", json={"mission": {**m, "p_kill": p.tolist()}, "team": TEAM}
    ).json()
    assert got["mission_hash"] == want["mission_hash"] and got["p_kill_hash"] == want["p_kill_hash"]
    for s in want["plans"]:
        assert got["plans"][s]["paths"] == want["plans"][s]["paths"]
        assert got["plans"][s]["exact"] == want["plans"][s]["exact"]
    # the edited map is a base in its turn
    again = {
        **delta,
        "p_kill_base": got["p_kill_hash"],
        "p_kill_changes": {"cells": [], "values": []},
    }
    assert (
        client.post("/api/plan", json={"mission": again, "team": TEAM}).json()["mission_hash"]
        == want["mission_hash"]
    )


@pytest.mark.parametrize("how", ["fast", "slow", "background"])
def test_p_kill_changes__every_plan_answer_names_its_base(client, how):
    # a slow strategy's answer (and a job's) once came without p_kill_hash: no base to edit on
    m = mission_of("tiny")
    strategy = "same" if how == "fast" else ["optimize", "same"]
    body = {"mission": m, "team": {"n_uavs": 2, "strategy": strategy}}
    if how == "background":
        job = client.post("/api/plan", json={**body, "background": True}).json()
        assert job["p_kill_hash"]
        res = wait_job(client, job["job"])["result"]
        assert res["p_kill_hash"] == job["p_kill_hash"]
    else:
        res = client.post("/api/plan", json=body).json()
    base = client.post("/api/plan", json={"mission": m}).json()["p_kill_hash"]
    assert res["p_kill_hash"] == base
    p = np.array(m["p_kill"])
    delta = {
        **_without_p(m),
        "p_kill_base": res["p_kill_hash"],
        "p_kill_changes": {"cells": [1], "values": [0.5]},
    }
    p[1] = 0.5
    want = client.post("/api/plan", json={"mission": {**m, "p_kill": p.tolist()}}).json()
    got = client.post("/api/plan", json={"mission": delta}).json()
    assert got["mission_hash"] == want["mission_hash"]


@pytest.mark.parametrize(
    ("changes", "status", "words"),
    [
        ({"cells": [1], "values": [0.5, 0.6]}, 400, "same length"),
        ({"cells": [900], "values": [0.5]}, 400, "[0, 900)"),
        ({"cells": [10**30], "values": [0.5]}, 400, "cell ids"),
        ({"cells": [1.0], "values": [0.5]}, 400, "cell ids"),
        ({"cells": [1], "values": [1.5]}, 400, "p_kill"),
        ({"cells": [1], "values": ["x"]}, 400, "values"),
        ([1, 2], 400, "p_kill_changes"),
    ],
)
def test_p_kill_changes__bad_changes_are_refused(client, changes, status, words):
    m = mission_of("paper")
    base = client.post("/api/plan", json={"mission": m}).json()["p_kill_hash"]
    delta = {**_without_p(m), "p_kill_base": base, "p_kill_changes": changes}
    assert_refused(client.post("/api/plan", json={"mission": delta}), status, words)


def test_p_kill_changes__an_unknown_base_asks_for_the_whole_map(client):
    delta = {
        **_without_p(mission_of("paper")),
        "p_kill_base": "0" * 32,
        "p_kill_changes": {"cells": [], "values": []},
    }
    assert_refused(client.post("/api/plan", json={"mission": delta}), 409, "send the whole map")
    assert_refused(
        client.post("/api/plan", json={"mission": {**delta, "p_kill_base": 5}}), 409, "p_kill_base"
    )


def test_a_map_given_twice_is_refused_not_chosen(client):
    # the server chose one map without a word: p_kill_b64 over p_kill, and p_kill_base with its
    # changes over a p_kill sent beside them
    m = mission_of("paper")
    other = _b64(np.full(900, 0.5))
    res = client.post("/api/plan", json={"mission": {**m, "p_kill_b64": other}})
    assert_refused(res, 400, "both p_kill and p_kill_b64")
    base = client.post("/api/plan", json={"mission": m}).json()["p_kill_hash"]
    changes = {"cells": [1], "values": [0.5]}
    for key, value in (("p_kill", m["p_kill"]), ("p_kill_b64", other)):
        delta = {**_without_p(m), key: value, "p_kill_base": base, "p_kill_changes": changes}
        res = client.post("/api/plan", json={"mission": delta})
        assert_refused(res, 400, f"p_kill_base and {key}")
    res = client.post("/api/plan", json={"mission": {**m, "p_kill_changes": changes}})
    assert_refused(res, 400, "p_kill_changes without p_kill_base")
