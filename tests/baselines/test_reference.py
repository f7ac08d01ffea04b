"""Tests of baselines.reference: the reference (Bellman-Ford, §7 team) policy."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

import baselines.reference as reference
from baselines import ReferencePolicy
from baselines.observed import LazyRisk
from baselines.reference import DISJOINT_PENALTY, remaining_penalty
from planners import plan_path
from planners.team.strategies import team_paths
from uavthreat_env.envs.gym_env import UAVThreatEnv
from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.evaluation import evaluate_policy, exact_outcome
from uavthreat_env.grid import SquareGrid
from uavthreat_env.risk import RiskMap
from uavthreat_env.scenario import MapEvent, Scenario
from uavthreat_env.scenarios import barrier, random_areas, tiny
from uavthreat_env.sim import BatchSim

SEED_K2 = 2  # a 15x15 map on which §9's optimize beats §7 for 2 of 3 (exact 0.62 against 0.32)


def _within_4_sigma(freq: float, p: float, n: int) -> bool:
    sigma = math.sqrt(max(p * (1 - p), 1e-12) / n)
    return abs(freq - p) <= 4 * sigma + 1e-12


def _fly(env, policy, seed=0):
    """One episode; returns each agent's trail of cells (origin first) and the final infos."""
    obs, infos = env.reset(seed=seed)
    trails = {a: [int(env.sim.position[0, i])] for i, a in enumerate(env.possible_agents)}
    last = dict(infos)
    while env.agents:
        live = list(env.agents)
        actions, state = policy.predict({a: obs[a] for a in live})
        assert state is None and set(actions) == set(live)
        obs, _, _, _, infos = env.step(actions)
        last.update(infos)
        for a in live:
            trails[a].append(int(env.sim.position[0, env.possible_agents.index(a)]))
    return trails, last


# --------------------------------------------------------------------------- static maps
def test_reference__team_success_matches_exact_outcome_on_a_static_map():
    sc = barrier(rows=8, cols=8, band_rows=2, p_low=0.1, p_high=0.3, seed=1, n_uavs=3)
    policy = ReferencePolicy(penalty=1.0, c=0.1)
    n = 1500
    report = evaluate_policy(sc, policy, n, seed=3)
    paths = [policy.initial_paths[a] for a in ("uav_0", "uav_1", "uav_2")]
    # the plans are the §7 sequential-penalty paths of the map (no replans on a static map)
    expected = team_paths(
        sc.risk, sc.origin, sc.target, 3, "sequential-penalty", c=0.1, penalty=1.0
    )
    assert [p.tolist() for p in paths] == [p.cells.tolist() for p in expected]
    assert policy.replans == []
    exact = exact_outcome(sc.risk, paths)
    assert 0.05 < exact[3] < 0.95 and 0.05 < exact[0] + exact[1]  # a non-trivial mission
    for j in range(4):
        assert _within_4_sigma(report.distribution[j], exact[j], n), (j, report, exact)
    assert _within_4_sigma(report.p_at_least(1), float(exact[1:].sum()), n)


def test_reference__runs_on_the_single_uav_gymnasium_env():
    sc = barrier(rows=6, cols=6, band_rows=1, p_low=0.2, p_high=0.4, seed=2, n_uavs=1)
    env = UAVThreatEnv(scenario=sc)
    policy = ReferencePolicy(c=0.1)
    n, arrived = 600, 0
    for e in range(n):
        obs, _ = env.reset(seed=e)
        done = False
        while not done:
            action, _ = policy.predict(obs)
            assert isinstance(action, int)
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
        arrived += bool(info["reached"])
    best = plan_path(sc.risk, sc.origin, sc.target, c=0.1)
    assert policy.initial_paths["uav_0"].tolist() == best.cells.tolist()
    assert _within_4_sigma(arrived / n, best.survival, n)


@pytest.mark.parametrize("kind", ["square4", "hex"])
def test_reference__reads_the_grid_kind_from_the_action_mask(kind):
    sc = random_areas(9, 11, k=3, seed=4, grid=kind, n_uavs=1)
    env = parallel_env(scenario=sc)
    policy = ReferencePolicy(c=0.1)
    trails, last = _fly(env, policy)
    assert policy.grid == sc.grid
    best = plan_path(sc.risk, sc.origin, sc.target, c=0.1)
    assert policy.initial_paths["uav_0"].tolist() == best.cells.tolist()
    if last["uav_0"]["reached"]:
        assert trails["uav_0"] == best.cells.tolist()


# --------------------------------------------------------------------------- replanning
def _corridor_with_event(n_uavs: int = 1) -> tuple[Scenario, set[int]]:
    """A 5x9 zero-risk map; at step 2 a wall of threats appears on the c = 0.1 plan, 4 and 5
    moves from the origin (the plan's cells there and the cells above and below them)."""
    g = SquareGrid(5, 9)
    prior = RiskMap.from_kill_probability(g, np.zeros(45))
    plan = plan_path(prior, (2, 0), (2, 8), c=0.1).cells
    wall = []
    for cell in plan[4:6]:
        r, c = g.row_col(int(cell))
        wall += [g.index(rr, c) for rr in (r - 1, r, r + 1) if 0 <= rr < 5]
    new = prior.with_p_kill(wall, 0.8)
    sc = Scenario(
        g, prior, (2, 0), (2, 8), n_uavs=n_uavs, time_limit=45, events=(MapEvent(new, step=2),)
    )
    return sc, set(wall)


def test_reference__replans_after_a_scripted_event_and_avoids_the_new_threat():
    sc, wall = _corridor_with_event()
    policy = ReferencePolicy(c=0.1)
    trails, last = _fly(parallel_env(scenario=sc), policy)
    initial = policy.initial_paths["uav_0"].tolist()
    assert initial == plan_path(sc.risk, sc.origin, sc.target, c=0.1).cells.tolist()
    assert len(initial) == 9  # 8 moves, a shortest route
    assert wall & set(initial[3:]) and not wall & set(initial[:3])  # the threat is ahead
    flown = trails["uav_0"]
    assert last["uav_0"]["reached"] and flown[-1] == sc.target_cell
    assert flown != initial and not wall & set(flown)
    assert flown[:3] == initial[:3]  # the report came after two moves
    assert len(policy.replans) == 1 and policy.replans[0]["cells"] == {"uav_0": initial[2]}


def test_reference__replans_on_paper_dynamic():
    from uavthreat.experiments.paper_demo.dynamic import fly_dynamic
    from uavthreat_env.scenarios import paper_dynamic

    sc = paper_dynamic(report_cell=(21, 17))
    run = fly_dynamic(sc, ReferencePolicy(c=0.0), seed=0)
    new = set(np.flatnonzero(sc.events[0].risk.p_kill != sc.risk.p_kill).tolist())
    assert run.report_step == 13 and run.report_cell == int(run.flown[13])
    assert set(run.initial.tolist()) & new
    assert not set(run.flown.tolist()) & new
    assert run.flown[:14].tolist() == run.initial[:14].tolist()
    assert run.flown.tolist() != run.initial.tolist()


def test_remaining_penalty__only_cells_still_to_fly_count():
    rem = [np.array([5, 6, 7, 9]), np.array([6, 9]), np.array([], dtype=np.int64)]
    pen = remaining_penalty(10, rem, 0.5, target=9)
    assert pen.tolist() == [0, 0, 0, 0, 0, 0.5, 1.0, 0.5, 0, 0]  # target never penalised


def test_reference__replan_penalises_the_remaining_cells_of_earlier_uavs(monkeypatch):
    sc, _ = _corridor_with_event(n_uavs=2)
    seen = []
    real = reference.ReferencePolicy._set_slot_penalty

    def spy(self, planner, slot, remaining, target):
        real(self, planner, slot, remaining, target)
        # the penalty the slot's replanner now holds: remaining_penalty of those cells
        want = remaining_penalty(planner.grid.n_cells, remaining, 0.7, target)
        seen.append(([r.tolist() for r in remaining], slot, planner.penalty.copy(), want))

    monkeypatch.setattr(reference.ReferencePolicy, "_set_slot_penalty", spy)
    policy = ReferencePolicy(penalty=0.7, c=0.1)
    trails, _ = _fly(parallel_env(scenario=sc), policy)
    assert len(policy.replans) == 1
    # at the start uav_1's replanner is labelled with 0.7 on uav_0's start plan; at the
    # replan uav_0 is replanned first with no penalty, and uav_1 then gets 0.7 on uav_0's new
    # plan after its current cell, and on none of the cells uav_0 has already flown
    start = [policy.initial_paths["uav_0"][1:].tolist()]
    assert [s[0] for s in seen] == [start, [policy.paths["uav_0"][1:].tolist()]]
    assert [s[1] for s in seen] == [1, 1]
    for _, _, held, want in seen:
        np.testing.assert_array_equal(held, want)
        assert held.max() == 0.7
    flown0 = set(trails["uav_0"][:3])
    assert not flown0 & set(seen[1][0][0])
    assert not seen[1][2][sorted(flown0)].any()
    # and the replanned UAVs take different routes round the wall
    assert policy.paths["uav_0"].tolist() != policy.paths["uav_1"].tolist()


def _open_ground_with_events(n_uavs: int = 3):
    """A 14x14 map, zero risk but for a few threats; a report far from every route at step 2
    and a new threat on the routes at step 4."""
    g = SquareGrid(14, 14)
    p = np.zeros(g.n_cells)
    p[[g.index(3, 9), g.index(4, 9), g.index(9, 3)]] = 0.6
    prior = RiskMap.from_kill_probability(g, p)
    far = prior.with_p_kill([g.index(13, 13), g.index(12, 13)], 0.7)
    ahead = far.with_p_kill([g.index(r, c) for r in range(5, 8) for c in range(1, 5)], 0.5)
    events = (MapEvent(far, step=2), MapEvent(ahead, step=4))
    return Scenario(g, prior, (13, 6), (0, 0), n_uavs=n_uavs, time_limit=60, events=events)


def test_reference__team_replan_keeps_routes_that_are_still_least_cost():
    """A report off every route: each UAV's replan is the rest of its own plan, not another of
    the many equal-cost routes of open ground (D* Lite's plan(prefer=)), so the penalties of
    the later UAVs do not move."""
    sc = _open_ground_with_events()
    policy = ReferencePolicy(c=0.1)
    env = parallel_env(scenario=sc)
    obs, _ = env.reset(seed=0)
    for _ in range(3):  # the report comes with the observation after the second step
        before = {a: p[policy._index[a] :].copy() for a, p in policy.paths.items()}
        actions, _ = policy.predict(obs)
        obs, *_ = env.step(actions)
    assert len(policy.replans) == 1
    for a in env.possible_agents:
        assert policy.paths[a].tolist() == before[a][1:].tolist()  # one move on, same route


def test_reference__replans_from_the_changed_cells_as_from_the_whole_map(monkeypatch):
    """The replans read only the cells a report changed (never the whole belief as float64),
    and fly exactly as a policy that compares the whole map."""
    sc = _open_ground_with_events()
    converted = []
    real = LazyRisk.p_kill

    def spy(self):
        converted.append(self)
        return real.fget(self)

    monkeypatch.setattr(LazyRisk, "p_kill", property(spy))
    sparse = ReferencePolicy(c=0.1)
    trails, _ = _fly(parallel_env(scenario=sc), sparse)
    assert len(sparse.replans) == 2 and not converted
    lazy = reference.ReferencePolicy._lazy_risk
    monkeypatch.setattr(  # the changed cells are not passed on: the replanners compare the map
        reference.ReferencePolicy, "_lazy_risk", lambda self, belief, *_: lazy(self, belief)
    )
    full = ReferencePolicy(c=0.1)
    assert _fly(parallel_env(scenario=sc), full)[0] == trails
    assert len(converted) == 2  # the whole-map path was taken at both replans
    assert {a: p.tolist() for a, p in full.paths.items()} == {
        a: p.tolist() for a, p in sparse.paths.items()
    }


# --------------------------------------------------------------------------- strategies
def test_reference__same_and_disjoint_strategies():
    sc = barrier(rows=8, cols=8, band_rows=2, p_low=0.1, p_high=0.3, seed=1, n_uavs=3)
    env = parallel_env(scenario=sc)
    obs, _ = env.reset(seed=0)
    same = ReferencePolicy(strategy="same", c=0.1)
    same.predict(obs)
    best = plan_path(sc.risk, sc.origin, sc.target, c=0.1).cells.tolist()
    assert [p.tolist() for p in same.initial_paths.values()] == [best] * 3
    disjoint = ReferencePolicy(strategy="disjoint", c=0.1)
    disjoint.predict(obs)
    inner = [set(p[1:-1].tolist()) for p in disjoint.initial_paths.values()]
    assert all(not inner[i] & inner[j] for i in range(3) for j in range(i + 1, 3))
    zero = ReferencePolicy(penalty=0.0, c=0.1)
    zero.predict(obs)
    assert [p.tolist() for p in zero.initial_paths.values()] == [best] * 3


def test_reference__optimize_flies_the_section9_team_and_beats_section7_on_two_of_three():
    """strategy="optimize" starts on optimize_paths' team for the mission's k; on a latent
    random-areas map where the §7 spreading costs the second arrival, its exact P(>= 2) is the
    higher, and the Monte Carlo of the episodes it flies agrees with that exact value."""
    sc = random_areas(15, 15, k=15, seed=SEED_K2, model="latent", n_uavs=3)
    env = parallel_env(scenario=sc, observation="grid", reward="at_least_k", k=2)
    obs, _ = env.reset(seed=0)
    policies = {s: ReferencePolicy(strategy=s, k=2) for s in ("sequential-penalty", "optimize")}
    for policy in policies.values():
        policy.predict(obs)
    want = team_paths(sc.risk, sc.origin, sc.target, 3, "optimize", k=2)
    flown = [p.tolist() for p in policies["optimize"].initial_paths.values()]
    assert flown == [p.cells.tolist() for p in want]
    p7, p9 = (
        float(exact_outcome(sc.risk, list(p.initial_paths.values()))[2:].sum())
        for p in policies.values()
    )
    assert p9 > p7 + 0.05
    n = 2000
    mc = evaluate_policy(env, ReferencePolicy(strategy="optimize", k=2), n, seed=3)
    assert _within_4_sigma(mc.p_at_least(2), p9, n)


def test_reference__disjoint_replans_keep_uavs_apart():
    sc, wall = _corridor_with_event(n_uavs=2)
    policy = ReferencePolicy(strategy="disjoint", c=0.1)
    trails, _ = _fly(parallel_env(scenario=sc), policy)
    assert len(policy.replans) == 1
    a, b = (policy.paths[u][1:-1].tolist() for u in ("uav_0", "uav_1"))
    assert not set(a) & set(b) and not (set(a) | set(b)) & wall
    assert DISJOINT_PENALTY > 10.0


# --------------------------------------------------------------------------- determinism
def test_reference__deterministic_evaluation_and_new_episodes_are_detected():
    sc = barrier(rows=8, cols=8, band_rows=2, p_low=0.1, p_high=0.3, seed=1, n_uavs=2)
    r1 = evaluate_policy(sc, ReferencePolicy(c=0.1), 200, seed=5)
    r2 = evaluate_policy(sc, ReferencePolicy(c=0.1), 200, seed=5)
    assert np.array_equal(r1.counts, r2.counts)
    # one instance reused over episodes flies the same paths every episode
    sc2, _ = _corridor_with_event()
    env = parallel_env(scenario=sc2)
    policy = ReferencePolicy(c=0.1)
    first, _ = _fly(env, policy, seed=1)
    second, _ = _fly(env, policy, seed=2)
    assert first == second and len(policy.replans) == 1
    # episode_start forces a fresh plan even where the observation looks expected
    obs, _ = env.reset(seed=0)
    policy.predict(obs)
    policy.predict(obs, episode_start=True)
    assert policy.flown == {"uav_0": [sc2.origin_cell]}


# --------------------------------------------------------------------------- the real map
def _two_routes(top: float, bottom: float) -> Scenario:
    """3x3, 4-connected, a deadly centre: two 4-move routes around it, over the top row (P(S)
    ``top``) or the bottom row (``bottom``)."""
    g = SquareGrid(3, 3, connectivity=4)
    p = np.zeros((3, 3))
    p[0, :] = top
    p[2, :] = bottom
    p[1, 1] = 0.9
    return Scenario(g, RiskMap.from_kill_probability(g, p), (1, 0), (1, 2), n_uavs=1)


@pytest.mark.parametrize("safer", ["top", "bottom"])
def test_reference__bound_to_the_env_it_plans_on_the_real_map(safer):
    # the routes differ by 1e-9 in P(S): below float32 resolution, so the observation's
    # belief channel shows a tie that only the real (float64) map breaks
    lo, hi = 0.1, 0.1 + 1e-9
    sc = _two_routes(lo, hi) if safer == "top" else _two_routes(hi, lo)
    assert np.float32(lo) == np.float32(hi)
    best = plan_path(sc.risk, sc.origin, sc.target, c=0.1).cells.tolist()
    env = parallel_env(scenario=sc, observation="grid")
    policy = ReferencePolicy(c=0.1, env=env)
    obs, _ = env.reset(seed=0)
    policy.predict(obs)
    assert policy.initial_paths["uav_0"].tolist() == best
    assert policy.grid is env.sim.grid  # the environment's grid, not one rebuilt
    row = 0 if safer == "top" else 2
    assert sc.grid.row_col(int(best[2]))[0] == row


def test_reference__decoding_the_observation_cannot_see_the_real_map():
    # the same maps without the environment: one of the two plans is the riskier route,
    # which is why the bound policy reads the simulation (the test above is not vacuous)
    lo, hi = 0.1, 0.1 + 1e-9
    wrong = 0
    for sc in (_two_routes(lo, hi), _two_routes(hi, lo)):
        env = parallel_env(scenario=sc, observation="grid")
        obs, _ = env.reset(seed=0)
        policy = ReferencePolicy(c=0.1)
        policy.predict(obs)
        best = plan_path(sc.risk, sc.origin, sc.target, c=0.1).cells.tolist()
        wrong += policy.initial_paths["uav_0"].tolist() != best
    assert wrong == 1


def test_reference__bound_policy_replans_on_the_simulation_belief(monkeypatch):
    sc, wall = _corridor_with_event()
    env = parallel_env(scenario=sc)
    policy = ReferencePolicy(c=0.1).bind(env)
    risks = []
    real = reference.ReferencePolicy._replanner_for

    def spy(self, risk, target):
        # the map each plan of the replanner is made on, and the planner's own P(S) after it
        planner = real(self, risk, target)
        risks.append((risk, env.sim.belief_p_kill_of(0).copy(), planner.risk.p_kill.copy()))
        return planner

    monkeypatch.setattr(reference.ReferencePolicy, "_replanner_for", spy)
    trails, last = _fly(env, policy)
    assert last["uav_0"]["reached"] and not wall & set(trails["uav_0"])
    assert len(policy.replans) == 1 and len(risks) == 2  # the labelling at the start, the replan
    risk, belief, held = risks[-1]  # the replan after the event: the simulation's float64 belief
    assert risk.p_kill.dtype == np.float64 and np.array_equal(risk.p_kill, belief)
    assert np.array_equal(held, belief)  # the replanner was updated to it
    assert risk.model == sc.risk.model and risk.grid is env.sim.grid


def test_reference__bind_errors():
    env = parallel_env(scenario=tiny())
    with pytest.raises(ValueError, match="env=.*no 'sim'"):
        ReferencePolicy(env=object())
    vec = types.SimpleNamespace(sim=BatchSim(tiny(), 4, seed=0))
    with pytest.raises(ValueError, match="4 episodes at once"):
        ReferencePolicy(env=vec)
    with pytest.raises(ValueError, match="both given"):
        ReferencePolicy(grid=env.sim.grid, env=env)
    with pytest.raises(ValueError, match="built with grid="):
        ReferencePolicy(grid=env.sim.grid).bind(env)


# --------------------------------------------------------------------------- errors
def test_reference__optimize_refuses_a_k_above_the_team_size():
    """k = 5 of a 2-UAV team is no mission the team can fly: refused as team_paths refuses it,
    not flown as k = 2."""
    env = parallel_env(scenario=tiny(n_uavs=2), observation="grid")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"k=5 is out of range.*n_uavs=2"):
        ReferencePolicy(strategy="optimize", k=5).predict(obs)
    actions, _ = ReferencePolicy(strategy="optimize", k=2).predict(obs)
    assert set(actions) == set(env.agents)


def test_reference__bad_arguments():
    with pytest.raises(ValueError, match="strategy='optimise'"):
        ReferencePolicy(strategy="optimise")
    with pytest.raises(ValueError, match="k=0"):
        ReferencePolicy(strategy="optimize", k=0)
    with pytest.raises(ValueError, match="penalty=-1"):
        ReferencePolicy(penalty=-1)
    with pytest.raises(ValueError, match="penalty=nan"):
        ReferencePolicy(penalty=float("nan"))
    with pytest.raises(ValueError, match="penalty='a'"):
        ReferencePolicy(penalty="a")
    with pytest.raises(ValueError, match="c=-0.5"):
        ReferencePolicy(c=-0.5)
    with pytest.raises(ValueError, match="grid="):
        ReferencePolicy(grid="square")


def test_reference__bad_observations():
    env = parallel_env(scenario=tiny(), observation="local")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="observation='grid'"):
        ReferencePolicy().predict(obs)
    genv = parallel_env(scenario=tiny(n_uavs=2))
    gobs, _ = genv.reset(seed=0)
    with pytest.raises(ValueError, match="empty dict"):
        ReferencePolicy().predict({})
    with pytest.raises(ValueError, match="without an 'observation' entry"):
        ReferencePolicy().predict({"uav_0": {"action_mask": gobs["uav_0"]["action_mask"]}})
    with pytest.raises(ValueError, match="grid="):
        ReferencePolicy(grid=SquareGrid(4, 4)).predict(gobs)
    bad = {"observation": gobs["uav_0"]["observation"].copy()}
    bad["observation"][1] = 0.0
    with pytest.raises(ValueError, match="0 own cell"):
        ReferencePolicy().predict(bad)
    other = {k: {"observation": v["observation"].copy()} for k, v in gobs.items()}
    other["uav_1"]["observation"][3] = 0.0
    other["uav_1"]["observation"][3, 4, 6] = 1.0
    with pytest.raises(ValueError, match="different targets"):
        ReferencePolicy().predict(other)
    neg = {"observation": gobs["uav_0"]["observation"].copy()}
    neg["observation"][0, 0, 0] = -0.5
    with pytest.raises(ValueError, match="outside \\[0, 1\\]"):
        ReferencePolicy().predict(neg)


def test_evaluate_policy__team_policy_gets_the_dict_of_active_agents():
    class Stub:
        team_policy = True

        def __init__(self):
            self.calls = []

        def predict(self, observation, deterministic=True):
            self.calls.append(sorted(observation))
            return {a: 0 for a in observation}, None

    sc = tiny(n_uavs=3)
    env = parallel_env(scenario=sc)
    stub = Stub()
    evaluate_policy(env, stub, 3, seed=0)
    assert stub.calls and all(c and set(c) <= set(env.possible_agents) for c in stub.calls)
    assert stub.calls[0] == ["uav_0", "uav_1", "uav_2"]
