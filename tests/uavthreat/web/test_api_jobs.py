"""Numbers belong to a plan: hashes on every result, jobs off the request path with progress and
cancel, and a report that writes only the server's own numbers of the plans it shows."""

from __future__ import annotations

import io
import json
import socket
import threading
import time

import numpy as np
import pytest

from planners.team.strategies import STRATEGIES, team_paths
from uavthreat.web.app import create_app
from uavthreat.web.export import STRATEGY_COLORS, UAV_COLORS, map_png, page_rgb
from uavthreat.web.jobs import Job, JobBoard, JobCancelled
from uavthreat.web.mission import WebError, parse_mission
from uavthreat.web.plans import monte_carlo_work, plan_strategies
from uavthreat.web.server import BackgroundServer
from uavthreat_env import RiskMap
from uavthreat_env.evaluation import exact_outcome, monte_carlo
from uavthreat_env.scenarios import make_scenario

from .helpers import MODELS, assert_refused, mission_of, wait_job

TEAM3 = {"n_uavs": 3, "c": 0.1, "penalty": 1.0, "k": 1, "r_min": 0.2}


def _painted(m: dict, cells, value: float) -> dict:
    p = np.array(m["p_kill"])
    p[list(cells)] = value
    return {**m, "p_kill": p.tolist()}


# ------------------------------------------------------------------------------ hashes
def test_hashes__every_plan_carries_its_mission_and_paths(client):
    m = mission_of()
    a = client.post("/api/plan", json={"mission": m, "team": {**TEAM3, "strategy": "all"}}).json()
    assert len(a["mission_hash"]) == 32
    hashes = {s: p["plan_hash"] for s, p in a["plans"].items()}
    # the same paths on the same map have the same hash, whatever the strategy
    assert (hashes["same"] == hashes["optimize"]) == (
        a["plans"]["same"]["paths"] == a["plans"]["optimize"]["paths"]
    )
    path = a["plans"]["sequential-penalty"]["paths"][0]
    edited = _painted(m, [path[len(path) // 2]], 0.95)
    b = client.post("/api/plan", json={"mission": edited, "team": TEAM3}).json()
    assert b["mission_hash"] != a["mission_hash"]
    assert b["plans"]["sequential-penalty"]["plan_hash"] != hashes["sequential-penalty"]
    again = client.post("/api/plan", json={"mission": m, "team": TEAM3}).json()
    assert again["mission_hash"] == a["mission_hash"]
    assert again["plans"]["sequential-penalty"]["plan_hash"] == hashes["sequential-penalty"]
    ev = client.post(
        "/api/evaluate", json={"mission": m, "paths": a["plans"]["same"]["paths"]}
    ).json()
    assert ev["plan_hash"] == hashes["same"] and ev["mission_hash"] == a["mission_hash"]


def test_plans__kept_plans_are_the_plans(client):
    m = _painted(mission_of("paper"), [123], 0.123456789)  # a map no other test plans
    first = client.post(
        "/api/plan", json={"mission": m, "team": {**TEAM3, "strategy": "disjoint"}}
    ).json()
    second = client.post(
        "/api/plan", json={"mission": m, "team": {**TEAM3, "strategy": "disjoint"}}
    ).json()
    a, b = first["plans"]["disjoint"], second["plans"]["disjoint"]
    assert b.pop("cached") is True and a.pop("cached", False) is False
    assert a == b
    risk = parse_mission(m).risk()
    want = team_paths(risk, (29, 29), (2, 4), 3, "disjoint", c=0.1, k=1)
    assert b["paths"] == [p.cells.tolist() for p in want]


def test_plan__in_the_background_is_a_job_with_the_same_answer(client):
    m = mission_of("tiny")
    team = {"n_uavs": 2, "strategy": ["optimize", "same"]}
    job = client.post("/api/plan", json={"mission": m, "team": team, "background": True}).json()
    assert job["kind"] == "plan" and job["total"] == 2
    state = wait_job(client, job["job"])
    assert state["status"] == "done" and state["mission_hash"] == state["result"]["mission_hash"]
    direct = client.post("/api/plan", json={"mission": m, "team": team}).json()
    for s in ("optimize", "same"):
        assert direct["plans"][s]["paths"] == state["result"]["plans"][s]["paths"]


@pytest.mark.parametrize("kind", ["plan", "montecarlo"])
def test_jobs__a_cancel_reaches_inside_the_optimize_search(monkeypatch, kind):
    import planners.team.strategies as strategies

    # a map no other test plans (no kept plan); the cancel arrives during the seeds' sweep
    mission = parse_mission(_painted(mission_of("paper"), [321], 0.3141592 + 0.01 * len(kind)))
    team = {"n_uavs": 3, "k": 2, "strategy": "optimize"}
    job = Job(kind, lambda job: None)
    sweep, replaced = strategies._sweep, []

    def sweep_then_cancel(*args):
        out = sweep(*args)
        job.cancel()
        return out

    def replace(*args):
        replaced.append(1)
        raise AssertionError("the search went on after the cancel")

    monkeypatch.setattr(strategies, "_sweep", sweep_then_cancel)
    monkeypatch.setattr(strategies, "_replace_vehicle", replace)
    with pytest.raises(JobCancelled):
        if kind == "plan":
            plan_strategies(mission, team, job=job)
        else:
            monte_carlo_work(mission, team, {"episodes": 10, "seed": 0, "chunk_size": 10}, None)(
                job
            )
    assert not replaced


# ------------------------------------------------------------------------------ Monte Carlo jobs
def test_montecarlo__progress_per_batch_and_the_numbers_of_monte_carlo(client):
    m = mission_of("paper")
    body = {
        "mission": m,
        "team": TEAM3,
        "monte_carlo": {"episodes": 1000, "seed": 3, "chunk_size": 100},
    }
    job = client.post("/api/montecarlo", json=body).json()
    seen = set()
    while True:
        state = client.get(f"/api/jobs/{job['job']}").json()
        seen.add(state["done"])
        if state["status"] not in ("queued", "running"):
            break
        time.sleep(0.01)
    assert state["status"] == "done" and state["total"] == 2 * 10  # 10 batches per model
    plan = client.post("/api/plan", json={"mission": m, "team": TEAM3}).json()["plans"][
        "sequential-penalty"
    ]
    assert state["plan_hashes"] == {"sequential-penalty": plan["plan_hash"]}
    sc = make_scenario("paper")
    for model in MODELS:
        risk = RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)
        want = monte_carlo(risk, plan["paths"], 1000, seed=3, chunk_size=100)
        assert state["result"]["sequential-penalty"][model] == json.loads(
            json.dumps(want.to_dict())
        )


def _cancel_stops_it_within_a_second(client, job_id: str) -> None:
    """Cancel the running job ``job_id`` after its third step: it ends cancelled within a
    second, with no result and steps left undone."""
    while client.get(f"/api/jobs/{job_id}").json()["done"] < 3:
        time.sleep(0.02)
    t0 = time.monotonic()
    assert client.post(f"/api/jobs/{job_id}/cancel").json()["job"] == job_id
    while client.get(f"/api/jobs/{job_id}").json()["status"] == "running":
        time.sleep(0.02)
    state = client.get(f"/api/jobs/{job_id}").json()
    assert state["status"] == "cancelled" and time.monotonic() - t0 < 1.0
    assert state["result"] is None and state["done"] < state["total"]


def test_montecarlo__a_cancel_stops_within_a_second(client):
    body = {
        "mission": mission_of("paper"),
        "team": TEAM3,
        "monte_carlo": {"episodes": 1_000_000, "seed": 0, "chunk_size": 1},
    }
    job = client.post("/api/montecarlo", json=body).json()
    _cancel_stops_it_within_a_second(client, job["job"])


def test_montecarlo__a_new_job_supersedes_the_running_one(client):
    body = {"mission": mission_of("paper"), "team": TEAM3, "monte_carlo": {"episodes": 1_000_000}}
    first = client.post("/api/montecarlo", json=body).json()
    second = client.post("/api/montecarlo", json={**body, "monte_carlo": {"episodes": 200}}).json()
    assert wait_job(client, first["job"])["status"] == "cancelled"
    assert wait_job(client, second["job"])["status"] == "done"


def _evaluate_body(episodes: int, **mc) -> dict:
    m = mission_of("paper")
    sc = make_scenario("paper")
    paths = [p.cells.tolist() for p in team_paths(sc.risk, sc.origin, sc.target, 3, "disjoint")]
    return {"mission": m, "paths": paths, "monte_carlo": {"episodes": episodes, **mc}}


def test_evaluate__monte_carlo_in_the_background_is_a_job_with_the_same_answer(client):
    body = _evaluate_body(500, seed=4)
    job = client.post("/api/evaluate", json={**body, "background": True}).json()
    assert job["kind"] == "montecarlo" and job["total"] == 2  # one batch per model
    state = wait_job(client, job["job"])
    assert state["status"] == "done" and state["plan_hash"] == state["result"]["plan_hash"]
    assert state["result"] == client.post("/api/evaluate", json=body).json()
    assert_refused(
        client.post("/api/evaluate", json={**body, "monte_carlo": None, "background": True}),
        400,
        "background",
    )


def test_evaluate__a_cancel_stops_its_monte_carlo_within_a_second(client):
    body = {**_evaluate_body(1_000_000, chunk_size=1), "background": True}
    job = client.post("/api/evaluate", json=body).json()
    assert job["total"] == 2 * 1_000_000  # a step per simulator batch
    _cancel_stops_it_within_a_second(client, job["job"])


def test_evaluate__a_new_monte_carlo_job_supersedes_its_run_and_runs(client):
    answers = []
    waiting = threading.Thread(
        target=lambda: answers.append(
            client.post("/api/evaluate", json=_evaluate_body(10**6, chunk_size=1))
        )
    )
    waiting.start()
    deadline = time.monotonic() + 30
    while client.get("/api/health").json()["jobs"]["montecarlo"] == 0:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    body = {"mission": mission_of("paper"), "team": TEAM3, "monte_carlo": {"episodes": 200}}
    page = client.post("/api/montecarlo", json=body).json()
    assert wait_job(client, page["job"], timeout=30)["status"] == "done"
    waiting.join(30)
    assert_refused(answers[0], 409, "cancelled")


def test_evaluate__a_client_that_leaves_cancels_its_monte_carlo(root):
    app = create_app(root, "paper", warmup=False)
    body = json.dumps(_evaluate_body(10**6, chunk_size=1)).encode()
    with BackgroundServer(app) as server:
        port = int(server.url.rsplit(":", 1)[1].strip("/"))
        s = socket.create_connection(("127.0.0.1", port))
        s.sendall(
            f"POST /api/evaluate HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: "
            f"application/json\r\nX-Uavthreat-Token: {app.state.web.token}\r\n"
            f"Content-Length: {len(body)}\r\n\r\n".encode()
            + body
        )
        jobs = app.state.web.jobs
        deadline = time.monotonic() + 30
        while jobs.counts()["montecarlo"] == 0:
            assert time.monotonic() < deadline, "the Monte Carlo job never started"
            time.sleep(0.02)
        s.close()  # the client gives up
        deadline = time.monotonic() + 10
        while jobs.counts()["montecarlo"]:
            assert time.monotonic() < deadline, "the job ran on after its client left"
            time.sleep(0.05)


def test_jobs__a_kind_holds_a_bounded_queue():
    board = JobBoard(max_queued=2)
    gate = threading.Event()
    try:
        jobs = [board.submit(Job("plan", lambda job: gate.wait(5))) for _ in range(2)]
        with pytest.raises(WebError) as info:
            board.submit(Job("plan", lambda job: None))
        assert info.value.status == 503 and "busy" in str(info.value)
        assert board.counts()["plan"] == 2
        jobs[1].cancel()  # a queued job never starts
        assert jobs[1].status == "cancelled"
    finally:
        gate.set()
        board.shutdown()


def test_jobs__a_bug_in_a_job_is_logged_and_reported_without_internals(caplog):
    board = JobBoard()
    try:
        job = board.submit(Job("simulate", lambda job: {}["missing"]))
        job.future.result(5)
    finally:
        board.shutdown()
    assert job.status == "error" and "bug" in job.error and "missing" not in job.error
    assert any(r.exc_info for r in caplog.records)


# ------------------------------------------------------------------------------ the report
def _mc_job(client, m: dict, team: dict, episodes: int = 2000) -> dict:
    body = {"mission": m, "team": team, "monte_carlo": {"episodes": episodes, "seed": 1}}
    return wait_job(client, client.post("/api/montecarlo", json=body).json()["job"])


def test_export__writes_the_servers_monte_carlo_of_the_plan_shown(client):
    m = mission_of("paper")
    state = _mc_job(client, m, TEAM3)
    body = {"mission": m, "team": TEAM3, "seed": 4, "monte_carlo_result": state["result"]}
    html = client.post("/api/export", json=body).text
    rep = state["result"]["sequential-penalty"]["latent"]
    assert f"Monte Carlo ({rep['episodes']} episodes, seed 1, batch {rep['chunk_size']})" in html
    lo, hi = rep["interval_95"]["3"]
    assert f"{rep['p_at_least']['3']:.6f} [{lo:.6f}, {hi:.6f}]" in html
    assert html.count('class="errorbar"') == 0 and html.count("Monte Carlo ") >= 2
    assert "<circle" in html  # the chart's Monte Carlo estimates with their intervals
    by_job = client.post(
        "/api/export", json={"mission": m, "team": TEAM3, "monte_carlo_job": state["job"]}
    ).text
    assert f"{rep['p_at_least']['3']:.6f} [{lo:.6f}, {hi:.6f}]" in by_job


def test_export__refuses_the_monte_carlo_of_another_plan(client):
    """The stale row: Monte Carlo of the §8 plan, then P(S) = 0.95 painted on the path."""
    m = mission_of("paper")
    state = _mc_job(client, m, TEAM3)
    path = client.post("/api/plan", json={"mission": m, "team": TEAM3}).json()["plans"][
        "sequential-penalty"
    ]["paths"][0]
    edited = _painted(m, path[5:12], 0.95)
    body = {"mission": edited, "team": TEAM3, "monte_carlo_result": state["result"]}
    assert_refused(client.post("/api/export", json=body), 409, "not a Monte Carlo run of this plan")
    assert_refused(
        client.post(
            "/api/export",
            json={**body, "monte_carlo_result": None, "monte_carlo_job": state["job"]},
        ),
        409,
        "not a Monte Carlo run",
    )
    # numbers changed by hand are not the server's
    forged = json.loads(json.dumps(state["result"]))
    forged["sequential-penalty"]["latent"]["counts"] = [0, 0, 0, 2000]
    assert_refused(
        client.post(
            "/api/export", json={"mission": m, "team": TEAM3, "monte_carlo_result": forged}
        ),
        409,
        "not a Monte Carlo run",
    )
    html = client.post("/api/export", json={"mission": edited, "team": TEAM3}).text
    assert "Monte Carlo (" not in html and "<td>Monte Carlo</td><td>not run</td>" in html


def test_export__the_pages_colour_scale_curves_and_no_overflowing_blocks(client):
    g = make_scenario("tiny").grid
    m = mission_of("tiny")
    p = np.array(m["p_kill"])
    p[7] = 1.0  # impassable: black on the page
    m["p_kill"] = p.tolist()
    body = {"mission": m, "team": {"n_uavs": 2, "r_min": 0.3, "strategy": "all"}}
    html = client.post("/api/export", json=body).text
    assert html.count("data:image/png;base64,") == len(STRATEGIES)
    assert "refined length [m] (§6.2)" in html and "white-space:pre-wrap" in html
    assert "http://" not in html and "https://" not in html and "<script" not in html
    for s in STRATEGIES:
        assert STRATEGY_COLORS[s] in html
    np.testing.assert_array_equal(
        page_rgb(np.array([0.0, 0.6, 0.999, 1.0])),
        [[255, 255, 255], [213, 111, 117], [185, 15, 25], [0, 0, 0]],
    )
    mission = parse_mission(m)
    plan = client.post(
        "/api/plan", json={"mission": m, "team": {"n_uavs": 2, "r_min": 0.3}}
    ).json()["plans"]["sequential-penalty"]
    from matplotlib.image import imread

    img = (imread(io.BytesIO(map_png(mission, plan)))[..., :3] * 255).round().astype(int)
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert (0, 0, 0) in colours and (255, 255, 255) in colours
    for hexcolour in UAV_COLORS[:2]:  # both UAVs' paths are drawn in the page's colours
        rgb = tuple(int(hexcolour[i : i + 2], 16) for i in (1, 3, 5))
        assert rgb in colours, hexcolour
    assert g.n_cells == 35


def test_export__numbers_equal_exact_outcome(client):
    m = mission_of("paper")
    html = client.post(
        "/api/export", json={"mission": m, "team": {**TEAM3, "strategy": "disjoint"}}
    ).text
    sc = make_scenario("paper")
    paths = team_paths(sc.risk, sc.origin, sc.target, 3, "disjoint", c=0.1, k=1)
    for model in MODELS:
        risk = RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)
        for p in exact_outcome(risk, paths):
            assert f"{p:.6f}" in html


def test_export__names_the_settings_of_every_monte_carlo_run(client):
    # the parameters table gave the first run's episodes and seed for every run: a report
    # merged from two jobs said "2000 episodes, seed 1" of a run of 500 episodes, seed 7
    m = mission_of("paper")
    team = {**TEAM3, "strategy": "all"}
    first = _mc_job(client, m, team)["result"]
    body = {"mission": m, "team": team, "monte_carlo": {"episodes": 500, "seed": 7}}
    second = wait_job(client, client.post("/api/montecarlo", json=body).json()["job"])["result"]
    assert set(first) == set(STRATEGIES)
    merged = {"same": first["same"], "disjoint": second["disjoint"]}
    html = client.post(
        "/api/export", json={"mission": m, "team": team, "monte_carlo_result": merged}
    ).text
    b1, b2 = first["same"]["latent"]["chunk_size"], second["disjoint"]["latent"]["chunk_size"]
    row = html.split("<td>Monte Carlo</td><td>")[1].split("</td>")[0]
    assert f"2000 episodes, seed 1, batches of {b1} (same latent, same independent)" in row
    assert f"500 episodes, seed 7, batches of {b2} (disjoint latent, disjoint independent)" in row
    assert "not run for sequential-penalty, optimize" in row
    one = client.post(
        "/api/export", json={"mission": m, "team": team, "monte_carlo_result": first}
    ).text
    row = one.split("<td>Monte Carlo</td><td>")[1].split("</td>")[0]
    assert row == f"2000 episodes, seed 1, batches of {b1} per strategy and model"
