"""The JSON API of ``uavthreat serve``: plans, exact and Monte Carlo numbers against the library,
replays against the simulator, the report, and fuzzed input (never a 500)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uavthreat_env
from baselines import ReferencePolicy
from planners import refine_path
from planners.team.strategies import STRATEGIES, team_paths
from tests.fuzzing import examples
from uavthreat_env import RiskMap, SquareGrid
from uavthreat_env.evaluation import exact_outcome, monte_carlo
from uavthreat_env.scenarios import make_scenario

from .helpers import JSON, MODELS, assert_refused, beliefs_of, mission_of, wait_job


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


def test_plan__a_list_of_strategies_in_its_order(client):
    m = mission_of("paper")
    team = {"n_uavs": 2, "strategy": ["optimize", "same"]}
    plans = client.post("/api/plan", json={"mission": m, "team": team}).json()["plans"]
    assert list(plans) == ["optimize", "same"]
    sc = make_scenario("paper")
    for s in plans:
        want = team_paths(sc.risk, sc.origin, sc.target, 2, s)
        assert plans[s]["paths"] == [p.cells.tolist() for p in want]
    for bad in ([], ["same", "same"], ["all"], ["same", 3]):
        res = client.post("/api/plan", json={"mission": m, "team": {"strategy": bad}})
        assert_refused(res, 400, "strategy")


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
    assert_refused(client.post("/api/plan", content=body, headers=JSON), status, words)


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
        ([[899, 64]], "not adjacent"),  # the evaluator's message
        ([[899, 898]], "paths[0] runs from cell 899 to 898"),  # not to the target 64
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
    assert job["status"] in ("queued", "running") and job["kind"] == "montecarlo"
    state = wait_job(client, job["job"])
    assert state["status"] == "done", state
    # progress per simulator batch: 1500 episodes in batches of 1500 (one per run)
    assert state["done"] == state["total"] == 2 * len(STRATEGIES)
    plan_body = {"mission": body["mission"], "team": body["team"]}
    plans = client.post("/api/plan", json=plan_body).json()["plans"]
    assert state["plan_hashes"] == {s: plans[s]["plan_hash"] for s in STRATEGIES}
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
    changed = [f["t"] for f in frames if "belief" in f or "belief_changes" in f]
    assert changed == [0, event_step]  # the prior, then the report of the scripted event
    assert frames[event_step]["report"] is True
    assert "plans" in frames[event_step]  # the reference replanned on the new map
    beliefs = beliefs_of(frames, 30 * 30)
    np.testing.assert_allclose(
        beliefs[event_step], make_scenario("paper-dynamic").events[0].risk.p_kill, atol=1e-6
    )
    assert (
        out["summary"]["mission_hash"]
        == client.post("/api/plan", json={"mission": m}).json()["mission_hash"]
    )
    assert frames[-1]["active"] == [False, False]


def test_simulate__belief_beyond_the_budget_is_thinned_evenly(client, monkeypatch):
    import uavthreat.web.replay as replay

    body = {"mission": mission_of("tiny"), "seed": 0, "report_every": 1, "n_uavs": 2}
    full = client.post("/api/simulate", json=body).json()
    every = beliefs_of(full["frames"], 35)
    changes = [i for i, f in enumerate(full["frames"]) if "belief" in f or "belief_changes" in f]
    assert len(changes) >= 4 and not full["summary"]["belief_truncated"]
    cost = sum(
        2 * len(f["belief_changes"]["cells"]) for f in full["frames"] if "belief_changes" in f
    )
    monkeypatch.setattr(replay, "BELIEF_BUDGET", 35 + cost // 3)  # the prior and a few changes
    out = client.post("/api/simulate", json=body).json()
    frames = out["frames"]
    sent = [i for i, f in enumerate(frames) if "belief" in f or "belief_changes" in f]
    flagged = [i for i, f in enumerate(frames) if f.get("belief_changed")]
    assert out["summary"]["belief_truncated"] is True and out["summary"]["belief_stride"] > 1
    assert sent[0] == 0 and set(sent) | set(flagged) == set(changes) and flagged
    assert sent[-1] > changes[len(changes) // 2]  # spread over the episode, not only its start
    thinned = beliefs_of(frames, 35)
    for i in sent:  # every belief sent is the true one of its frame
        np.testing.assert_array_equal(thinned[i], every[i])


def test_simulate__moving_threats_are_sent_as_changes(client):
    body = {"mission": mission_of("paper"), "seed": 1, "threat_speed": 0.5, "n_uavs": 1}
    frames = client.post("/api/simulate", json=body).json()["frames"]
    assert "threats" in frames[0]
    assert any("threat_changes" in f for f in frames)
    env = uavthreat_env.parallel_env(
        scenario="paper", n_uavs=1, show_truth=True, observation="grid", threat_speed=0.5
    )
    policy = ReferencePolicy("sequential-penalty", 1.0, 0.0)
    obs, _ = env.reset(seed=1)
    truth = [np.flatnonzero(env.sim.true_threats(0) > 0)]
    while env.agents:
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        obs, *_ = env.step(actions)
        truth.append(np.flatnonzero(env.sim.true_threats(0) > 0))
    state = set()
    for f, want in zip(frames, truth, strict=True):
        if "threats" in f:
            state = set(f["threats"])
        elif "threat_changes" in f:
            state = (state | set(f["threat_changes"]["add"])) - set(f["threat_changes"]["remove"])
        assert state == set(want.tolist())


def test_a_certain_kill_at_the_origin_is_answered_not_a_500(client):
    m = mission_of("tiny")
    m["p_kill"][0] = 1.0  # the origin (0, 0): every UAV dies at reset
    res = client.post("/api/simulate", json={"mission": m, "n_uavs": 2})
    assert res.status_code == 200, res.text
    frames = res.json()["frames"]
    assert frames[0]["exposure"] == [None, None]  # -log(0), not a JSON number
    assert frames[-1]["neutralised"] == [True, True]
    plan = client.post("/api/plan", json={"mission": m, "team": {"n_uavs": 2}}).json()
    exact = plan["plans"]["sequential-penalty"]["exact"]["latent"]
    assert exact["distribution"] == [1.0, 0.0, 0.0]
    assert client.post("/api/export", json={"mission": m}).status_code == 200


def test_simulate__sensor_reports_and_moving_threats(client):
    m = mission_of("tiny")
    body = {"mission": m, "n_uavs": 1, "seed": 0, "report_every": 2, "threat_speed": 0.5}
    out = client.post("/api/simulate", json=body).json()
    assert sum("belief" in f for f in out["frames"]) >= 2
    assert any(f["report"] for f in out["frames"])


def test_simulate__optimize_pilot_flies_the_section9_team_for_its_k(client):
    """The reference pilot with strategy optimize starts on optimize_paths' team for its k."""
    from planners.team.strategies import team_paths
    from uavthreat.web.mission import parse_mission

    m = mission_of("tiny")
    pilot = {"kind": "reference", "strategy": "optimize", "k": 2}
    body = {"mission": m, "n_uavs": 2, "seed": 0, "pilot": pilot}
    out = client.post("/api/simulate", json=body).json()
    assert out["summary"]["pilot"] == {**pilot, "penalty": 1.0, "c": 0.0}
    mission = parse_mission(m)
    want = team_paths(mission.risk(), mission.origin, mission.target, 2, "optimize", k=2)
    assert list(out["frames"][0]["plans"].values()) == [p.cells.tolist() for p in want]


@pytest.mark.parametrize(
    ("extra", "status", "words"),
    [
        ({"pilot": {"kind": "oracle"}}, 400, "pilot kind"),
        ({"pilot": {"kind": "reference", "strategy": "optimise"}}, 400, "strategy='optimise'"),
        ({"pilot": {"kind": "reference", "strategy": "optimize", "k": 0}}, 400, "pilot k"),
        ({"seed": 2**53}, 400, "seed"),
        ({"background": "yes"}, 400, "background"),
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
    assert (
        "<td>replay seed (the page&#x27;s replay; no number here depends on it)</td><td>42</td>"
        in html
    )
    assert "<td>plan seed</td><td>none: planning is deterministic</td>" in html
    assert "uavthreat version" in html and "<svg" in html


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
    max_examples=examples(60),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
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
    res = client.post(f"/api/{endpoint}", content=json.dumps(body), headers=JSON)  # inf: 'Infinity'

    assert res.status_code < 500, (endpoint, key, value, res.text)
    if res.status_code >= 400:
        assert res.json()["error"]


_TINY = mission_of("tiny")


@pytest.mark.slow
def test_simulate__an_rl_model_trained_by_uavthreat_train_flies(client, root):
    from baselines.agents import SB3Policy, load_agent
    from baselines.training.train_config import TrainConfig
    from baselines.training.trainer import train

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


@pytest.mark.parametrize(
    ("team", "on_loop"),
    [
        ({"n_uavs": 8, "penalty": 1.0}, True),
        ({"n_uavs": 8, "penalty": None}, False),  # a sweep of 11 penalties per UAV
        ({"n_uavs": 8, "strategy": ["same", "sequential-penalty", "disjoint"]}, True),
        ({"n_uavs": 8, "penalty": None, "strategy": ["same", "disjoint"]}, True),  # no sweep
        ({"n_uavs": 2, "strategy": ["same", "disjoint"]}, True),
    ],
)
def test_plan__a_heavy_team_is_planned_off_the_event_loop(client, monkeypatch, team, on_loop):
    # the event loop planned any request on a small map itself, whatever its team: a penalty
    # sweep of 8 UAVs held it for a third of a second on 200x200, and every request waited
    import asyncio
    import base64

    import uavthreat.web.app as app_module

    seen = []
    plan = app_module.plan_strategies

    def spy(*args, **kwargs):
        try:
            asyncio.get_running_loop()
            seen.append(True)
        except RuntimeError:  # a worker thread has no running loop
            seen.append(False)
        return plan(*args, **kwargs)

    monkeypatch.setattr(app_module, "plan_strategies", spy)
    m = mission_of("random-areas", rows=100, cols=100, k=6, seed=3)
    p = base64.b64encode(np.asarray(m.pop("p_kill"), dtype="<f8").tobytes()).decode()
    res = client.post("/api/plan", json={"mission": {**m, "p_kill_b64": p}, "team": team})
    assert res.status_code == 200, res.text
    assert seen == [on_loop]
