"""Tests of the batched simulation core (uavthreat_env.sim): calibration against Eq. 2/3 and §7,
the rules of motion, events, moving threats, reports, rewards and every input error."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env import HexGrid, MapEvent, RiskMap, Scenario, SquareGrid
from uavthreat_env.sim import BatchSim, SimError, StepResult, paths_to_actions, resolve_scenario

# ------------------------------------------------------------------------------ helpers


def line_scenario(p_kill, model="latent", n_uavs=1, **kw) -> Scenario:
    """A 1 x n corridor, origin at the west end, target at the east end."""
    g = SquareGrid(1, len(p_kill))
    risk = RiskMap.from_kill_probability(g, p_kill, model)
    return Scenario(g, risk, (0, 0), (0, len(p_kill) - 1), n_uavs=n_uavs, **kw)


def box_scenario(grid=None, risk=None, n_uavs=2, **kw) -> Scenario:
    """A 3 x 5 map with two disjoint routes from (1, 0) to (1, 4): along row 0 and along row 2."""
    grid = grid or SquareGrid(3, 5)
    if risk is None:
        p = np.zeros(grid.n_cells)
        p[grid.index(0, 2)] = 0.3  # upper route
        p[grid.index(2, 2)] = 0.5  # lower route
        risk = RiskMap.from_kill_probability(grid, p, "latent")
    return Scenario(grid, risk, (1, 0), (1, 4), n_uavs=n_uavs, **kw)


def fly(sim: BatchSim, paths) -> None:
    """Fly fixed open-loop paths (one per UAV) in every episode until all are done."""
    table = paths_to_actions(sim.grid, paths)
    for row in table:
        sim.step(np.broadcast_to(row, (sim.n_envs, sim.n_uavs)).copy())
    while not sim.done.all():  # padding steps for UAVs that wait (none here)
        sim.step(np.zeros((sim.n_envs, sim.n_uavs), dtype=np.int64))


def within_4_sigma(freq: float, p: float, n: int) -> bool:
    sigma = math.sqrt(max(p * (1.0 - p), 1e-12) / n)
    return abs(freq - p) <= 4.0 * sigma + 1e-12


UPPER = lambda g: [g.index(1, 0), g.index(0, 1), g.index(0, 2), g.index(0, 3), g.index(1, 4)]  # noqa: E731
LOWER = lambda g: [g.index(1, 0), g.index(2, 1), g.index(2, 2), g.index(2, 3), g.index(1, 4)]  # noqa: E731

# ------------------------------------------------------------------------------ calibration


@pytest.mark.parametrize("model", ["latent", "independent"])
@pytest.mark.parametrize("kind", ["square", "hex"])
def test_sim__fixed_path_arrives_with_eq3_survival(model, kind):
    grid = SquareGrid(3, 5) if kind == "square" else HexGrid(3, 5)
    rng = np.random.default_rng(1)
    p = rng.uniform(0.0, 0.4, grid.n_cells)
    risk = RiskMap.from_kill_probability(grid, p, model)
    sc = Scenario(grid, risk, (1, 0), (1, 4), n_uavs=1)
    path = [grid.index(1, c) for c in range(5)]  # row 1 is a straight line on both grids
    N = 100_000
    sim = BatchSim(sc, N, seed=2)
    fly(sim, [path])
    freq = float(sim.arrived.mean())
    assert within_4_sigma(freq, risk.survival(path), N), (freq, risk.survival(path))
    # survivors' exposure is exactly -log of the Eq. 3 survival (origin included)
    alive = sim.arrived[:, 0]
    np.testing.assert_allclose(sim.exposure[alive, 0], -math.log(risk.survival(path)), rtol=1e-12)


def test_sim__general_map_with_false_detections_arrives_with_eq3_survival():
    grid = SquareGrid(1, 5)
    risk = RiskMap(
        grid,
        p_occupied=[0.2, 0.6, 0.3, 0.8, 0.0],
        p_detect_given_threat=0.7,
        p_detect_given_clear=0.15,
        p_kill_given_detect=0.6,
    )
    sc = Scenario(grid, risk, (0, 0), (0, 4))
    N = 100_000
    sim = BatchSim(sc, N, seed=3)
    flying = sim.active[:, 0].copy()
    first = sim.step(np.zeros((N, 1), dtype=np.int64))
    # detection on the entry of cell 1: P(D) = P(D|E) p + P(D|~E) (1 - p) (inside Eq. 2)
    assert within_4_sigma(
        float(first.detected[flying, 0].mean()), 0.7 * 0.6 + 0.15 * 0.4, int(flying.sum())
    )
    for _ in range(3):
        sim.step(np.zeros((N, 1), dtype=np.int64))
    assert sim.done.all()
    assert within_4_sigma(float(sim.arrived.mean()), risk.survival(range(5)), N)


def test_sim__two_uavs_on_one_path_latent_arrive_together():
    """§7 "same path": both arrive with probability 1 - p, never exactly one of them."""
    sc = line_scenario([0.0, 0.2, 0.3, 0.0], "latent", n_uavs=2)
    N = 100_000
    sim = BatchSim(sc, N, seed=4)
    fly(sim, [[0, 1, 2, 3], [0, 1, 2, 3]])
    both = sim.arrived.all(axis=1)
    one = sim.arrived.sum(axis=1) == 1
    s = sc.risk.survival([0, 1, 2, 3])  # 1 - p with p = 1 - 0.8 * 0.7
    assert within_4_sigma(float(both.mean()), s, N)
    assert not one.any()


def test_sim__two_uavs_on_one_path_independent_are_independent():
    sc = line_scenario([0.0, 0.2, 0.3, 0.0], "independent", n_uavs=2)
    N = 100_000
    sim = BatchSim(sc, N, seed=5)
    fly(sim, [[0, 1, 2, 3], [0, 1, 2, 3]])
    s = sc.risk.survival([0, 1, 2, 3])
    assert within_4_sigma(float(sim.arrived.all(axis=1).mean()), s * s, N)


def test_sim__disjoint_paths_neither_arrives_with_product_probability():
    """§7 "different paths": P(neither arrives) = p1 p2."""
    sc = box_scenario()
    g = sc.grid
    N = 100_000
    sim = BatchSim(sc, N, seed=6)
    fly(sim, [UPPER(g), LOWER(g)])
    neither = ~sim.arrived.any(axis=1)
    p1, p2 = 0.3, 0.5
    assert within_4_sigma(float(neither.mean()), p1 * p2, N)
    assert within_4_sigma(float(sim.arrived.all(axis=1).mean()), (1 - p1) * (1 - p2), N)


def test_sim__lazy_draws_match_full_field_draws():
    """Drawing presence on first entry is identical in distribution to drawing the field at reset."""
    sc = box_scenario(n_uavs=3)
    g = sc.grid
    paths = [UPPER(g), UPPER(g), LOWER(g)]
    N = 60_000
    counts = []
    for draw_all in (False, True):
        sim = BatchSim(sc, N, draw_all_threats=draw_all, seed=7)
        assert sim.lazy is (not draw_all)
        fly(sim, paths)
        counts.append(np.bincount(sim.arrived.sum(axis=1), minlength=4) / N)
    # 0, 1, 2, 3 arrivals: the two upper UAVs share the upper threat (latent), the lower is alone
    expected = np.array([0.3 * 0.5, 0.3 * 0.5, 0.7 * 0.5, 0.7 * 0.5])
    for c in counts:
        for k in range(4):
            assert within_4_sigma(c[k], expected[k], N), (c, expected)


def test_sim__origin_is_entered_at_reset_and_its_loss_reported_on_the_first_step():
    sc = line_scenario([0.4, 0.0, 0.0], "latent")
    N = 50_000
    sim = BatchSim(sc, N, seed=8)
    lost = sim.neutralised[:, 0].copy()
    assert within_4_sigma(float(lost.mean()), 0.4, N)
    assert not sim.active[lost, 0].any() and not sim.done.any()
    np.testing.assert_allclose(sim.exposure[:, 0], -math.log(0.6))
    res = sim.step(np.zeros((N, 1), dtype=np.int64))
    np.testing.assert_array_equal(res.terminated[:, 0], lost)
    np.testing.assert_array_equal(res.neutralised[:, 0], lost)
    assert sim.done[lost].all()
    np.testing.assert_array_equal(sim.position[lost, 0], 0)  # a lost UAV does not move


# ------------------------------------------------------------------------------ rules


def test_sim__masked_move_stays_is_flagged_and_exposed_again():
    sc = line_scenario([0.0, 0.1, 1.0, 0.0], "independent")  # cell 2 impassable
    B = 400
    sim = BatchSim(sc, B, seed=0)
    east, west = np.zeros((B, 1), dtype=np.int64), np.full((B, 1), 4)
    res = sim.step(west)  # off the grid
    assert res.invalid_move.all() and (sim.position == 0).all()
    res = sim.step(east)
    assert not res.invalid_move.any() and (sim.position == 1).all()
    alive = sim.active[:, 0].copy()
    assert 0 < alive.sum() < B
    before = sim.exposure.copy()
    res = sim.step(east)  # into the P(S) = 1 cell: masked, stays in cell 1 and re-enters it
    assert res.invalid_move[alive, 0].all() and (sim.position == 1).all()
    np.testing.assert_allclose(sim.exposure[alive, 0], before[alive, 0] - math.log(0.9))
    assert within_4_sigma(float(res.neutralised[alive, 0].mean()), 0.1, int(alive.sum()))
    mask = sim.action_mask()
    assert mask.shape == (B, 1, 8)
    assert not mask[:, 0, 0].any() and mask[:, 0, 4].all()  # east masked, west legal


def test_sim__truncation_at_max_cycles():
    sc = line_scenario([0.0] * 6)
    sim = BatchSim(sc, 3, max_cycles=2, seed=0)
    west = np.full((3, 1), 4)
    r1 = sim.step(west)
    r2 = sim.step(west)
    assert not r1.truncated.any() and r2.truncated.all() and sim.done.all()
    r3 = sim.step(west)  # finished episodes hold
    assert not r3.stepped.any() and sim.t.tolist() == [2, 2, 2]


def test_sim__rewards_individual_team_and_at_least_k():
    sc = box_scenario(risk=RiskMap.from_kill_probability(SquareGrid(3, 5), 0.0), n_uavs=3)
    g = sc.grid
    short = [g.index(1, c) for c in range(5)]  # 4 moves
    paths = [short, UPPER(g), short]  # UPPER is also 4 moves; all arrive at step 4
    for mode, expect in [("individual", [1, 1, 1]), ("team", [3, 3, 3]), ("at_least_k", [1, 1, 1])]:
        sim = BatchSim(sc, 2, reward=mode, k=2, reward_weights={"step_cost": 0.25}, seed=0)
        total = np.zeros((2, 3))
        for row in paths_to_actions(g, paths):
            total += sim.step(np.broadcast_to(row, (2, 3)).copy()).reward
        np.testing.assert_allclose(total, np.array([expect, expect]) - 4 * 0.25)


def test_sim__at_least_k_pays_once_when_the_kth_uav_arrives():
    g = SquareGrid(3, 5)
    sc = box_scenario(risk=RiskMap.from_kill_probability(g, 0.0), n_uavs=2)
    long = [
        g.index(1, 0),
        g.index(0, 1),
        g.index(0, 2),
        g.index(0, 3),
        g.index(0, 4),
        g.index(1, 4),
    ]
    short = [g.index(1, c) for c in range(5)]
    sim = BatchSim(sc, 1, reward="at_least_k", k=2, seed=0)
    rewards = [sim.step(row[None]).reward[0].tolist() for row in paths_to_actions(g, [short, long])]
    assert rewards[:4] == [[0, 0]] * 4 and rewards[4] == [0.0, 1.0]


def test_sim__same_seed_same_episodes_different_seed_differs():
    sc = box_scenario()
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 8, size=(30, 64, 2))

    def run(seed):
        sim = BatchSim(sc, 64, seed=seed, auto_reset=True)
        out = []
        for a in acts:
            r = sim.step(a)
            out.append(
                (sim.position.copy(), r.reward.copy(), r.terminated.copy(), sim.exposure.copy())
            )
        return out

    a, b, c = run(11), run(11), run(12)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    assert any(not np.array_equal(x[2], y[2]) for x, y in zip(a, c, strict=True))


def test_sim__reset_with_seed_restarts_the_stream():
    sim = BatchSim(box_scenario(), 500, seed=1)
    first = sim.neutralised.copy(), sim.truth.copy()
    a = np.ones((500, 2), dtype=np.int64)
    sim.step(a)
    t1 = sim.truth.copy()
    sim.reset(seed=1)
    sim.step(a)
    np.testing.assert_array_equal(sim.truth, t1)
    assert first[0].shape == (500, 2)


@pytest.mark.parametrize("reset", ["reset", "reset_episodes"])
def test_sim__copies_of_an_unseeded_sim_draw_their_own_streams(reset):
    # seeded from entropy at construction only, copies made before the first reset (pickle,
    # deepcopy, SuperSuit's vector envs) replayed one stream; the first reset draws afresh
    import copy
    import pickle

    def truths(sim):
        getattr(sim, reset)(*([] if reset == "reset" else [np.ones(sim.n_envs, dtype=bool)]))
        a = np.ones((sim.n_envs, 2), dtype=np.int64)
        return [sim.step(a) and sim.truth.copy() for _ in range(5)]

    new = BatchSim(box_scenario(), 64, threat_speed=0.5)
    twins = [pickle.loads(pickle.dumps(new)), copy.deepcopy(new)]
    assert not all(np.array_equal(x, y) for x, y in zip(*map(truths, twins), strict=True))
    seeded = BatchSim(box_scenario(), 64, threat_speed=0.5, seed=3)
    twins = [pickle.loads(pickle.dumps(seeded)), copy.deepcopy(seeded)]
    for x, y in zip(*map(truths, twins), strict=True):
        np.testing.assert_array_equal(x, y)


def test_sim__auto_reset_and_episode_mask():
    sc = line_scenario([0.0, 0.0, 0.0])
    sim = BatchSim(sc, 4, auto_reset=True, seed=0)
    east = np.zeros((4, 1), dtype=np.int64)
    sim.step(east)
    res = sim.step(east)
    assert res.terminated.all() and res.arrived.all()
    assert (sim.t == 0).all() and sim.active.all()  # reset in the same step
    hold = np.array([True, False, True, False])
    res = sim.step(east, episodes=hold)
    assert res.stepped.tolist() == hold.tolist() and sim.t.tolist() == [1, 0, 1, 0]


def test_sim__step_to_equals_step_with_directions():
    sc = box_scenario()
    g = sc.grid
    a = BatchSim(sc, 50, seed=3)
    b = BatchSim(sc, 50, seed=3)
    for nxt_up, nxt_low in zip(UPPER(g)[1:], LOWER(g)[1:], strict=True):
        ra = a.step_to(np.tile([nxt_up, nxt_low], (50, 1)))
    for row in paths_to_actions(g, [UPPER(g), LOWER(g)]):
        rb = b.step(np.broadcast_to(row, (50, 2)).copy())
    np.testing.assert_array_equal(a.arrived, b.arrived)
    np.testing.assert_array_equal(ra.reward, rb.reward)
    assert isinstance(ra, StepResult)


def test_sim__paths_to_actions_follow_grid_directions():
    g = SquareGrid(3, 5)
    table = paths_to_actions(g, [UPPER(g), [g.index(1, 0), g.index(1, 1)]])
    assert table.shape == (4, 2)
    cells = UPPER(g)
    for s in range(4):
        assert g.neighbors[cells[s], table[s, 0]] == cells[s + 1]
    assert table[0, 1] == g.direction_between(g.index(1, 0), g.index(1, 1))


# ------------------------------------------------------------------------------ events, motion, reports


def test_sim__step_event_replaces_belief_and_redraws_changed_cells():
    g = SquareGrid(1, 4)
    new = RiskMap.from_kill_probability(g, [0.0, 1.0, 0.0, 0.0])  # cell 1 becomes certain death
    sc = Scenario(
        g, RiskMap.from_kill_probability(g, 0.0), (0, 0), (0, 3), events=(MapEvent(new, step=1),)
    )
    sim = BatchSim(sc, 200, seed=0)
    assert sim.shared_belief and (sim.map_id == 0).all()
    res = sim.step(np.full((200, 1), 4))  # west: invalid, stays; the event fires at t = 1
    assert res.report.all() and (sim.map_id == 1).all()
    np.testing.assert_array_equal(sim.belief_p_kill()[0], new.p_kill)
    assert not sim.action_mask()[:, 0, 0].any()  # east into the now impassable cell is masked
    assert sim.belief_occupancy is sim._pocc  # still shared, not copied per episode


def test_sim__cell_event_fires_when_the_uav_enters_and_truth_follows_new_map():
    g = SquareGrid(1, 5)
    new = RiskMap.from_kill_probability(g, [0.0, 0.0, 1.0, 0.0, 0.0])
    ev = MapEvent(new, cell=1, uav=0)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.0), (0, 0), (0, 4), events=(ev,))
    sim = BatchSim(sc, 100, seed=0, draw_all_threats=True)
    res = sim.step(np.zeros((100, 1), dtype=np.int64))
    assert res.report.all() and (sim.truth[:, 2] == 1).all()  # redrawn from the event's map
    sim.step(np.zeros((100, 1), dtype=np.int64))  # masked: the belief says P(S) = 1 there
    assert sim.active.all() and (sim.position == 1).all()


def test_sim__event_for_missing_uav_is_an_error():
    g = SquareGrid(1, 3)
    ev = MapEvent(RiskMap.from_kill_probability(g, 0.0), cell=1, uav=2)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.0), (0, 0), (0, 2), events=(ev,))
    with pytest.raises(SimError, match="UAV 2"):
        BatchSim(sc, 1, n_uavs=2)


@settings(max_examples=examples(12), deadline=None)
@given(speed=st.floats(0.05, 1.0), seed=st.integers(0, 1000), report=st.sampled_from([None, 1, 3]))
def test_sim__moving_threats_keep_the_belief_a_probability_map(speed, seed, report):
    g = SquareGrid(4, 5)
    p = np.random.default_rng(seed).uniform(0, 0.6, g.n_cells)
    sc = Scenario(
        g, RiskMap.from_kill_probability(g, p), (0, 0), (3, 4), n_uavs=2, threat_speed=speed
    )
    sim = BatchSim(sc, 8, report_every=report, seed=seed)
    units = sim.truth.sum(axis=1).copy()
    rng = np.random.default_rng(seed)
    for _ in range(10):
        sim.step(rng.integers(0, 8, size=(8, 2)))
        b = sim.belief_occupancy
        assert np.isfinite(b).all() and (b >= 0).all() and (b <= 1).all()
        ps = sim.belief_p_kill()
        assert ((ps >= 0) & (ps <= 1)).all()
        np.testing.assert_array_equal(sim.truth.sum(axis=1), units)  # units move, never vanish


def test_sim__belief_propagation_spreads_mass_like_the_motion():
    """With one cell certainly occupied, the propagated belief equals the exact one-step motion."""
    g = SquareGrid(3, 3)
    p = np.zeros(9)
    p[4] = 1.0
    sc = Scenario(g, RiskMap.from_kill_probability(g, p), (0, 0), (2, 2), threat_speed=0.4)
    sim = BatchSim(sc, 1, seed=0)
    sim.step(np.array([[4]]))  # west: off the grid, stays
    b = sim.belief_occupancy[0]
    assert b[4] == pytest.approx(0.6)
    for c in (0, 1, 2, 3, 5, 6, 7, 8):
        assert b[c] == pytest.approx(0.4 / 8)


def test_sim__reports_pull_the_belief_toward_the_truth():
    g = SquareGrid(4, 4)
    p = np.full(16, 0.5)
    p[0] = 0.0  # the UAV waits in a safe origin while the reports come in
    sc = Scenario(g, RiskMap.from_kill_probability(g, p), (0, 0), (3, 3))
    sim = BatchSim(sc, 200, report_every=1, report_p_detect=0.9, report_p_false_alarm=0.1, seed=0)
    assert not sim.lazy and not sim.shared_belief
    for _ in range(6):
        res = sim.step(np.full((200, 1), 4))  # hold in the origin (west is off the grid)
        assert res.report.all()
    truth = sim.truth > 0
    b = sim.belief_occupancy
    assert b[truth].mean() > 0.9 and b[~truth].mean() < 0.1
    assert (b[:, 0] == 0.0).all()  # a certain belief is not moved by false alarms


def test_sim__patrol_units_are_present_and_known():
    g = SquareGrid(1, 4)
    sc = Scenario(g, RiskMap.from_kill_probability(g, 0.0), (0, 0), (0, 3), patrols=((2, 1),))
    sim = BatchSim(sc, 1, seed=0)
    assert sim.patrol_cells(0).tolist() == [2]
    assert sim.belief_p_kill()[0, 2] == 1.0 and sim.true_threats(0)[2] >= 1
    sim.step(np.array([[4]]))
    assert sim.patrol_cells(0).tolist() == [1]
    assert not sim.action_mask()[0, 0, 0]  # east into the patrol cell (P(S) = 1) is masked


def test_sim__resolve_scenario_by_name():
    sc = resolve_scenario("tiny")
    assert sc.name == "tiny"
    sim = BatchSim("tiny", 2, seed=0)
    assert sim.grid == sc.grid


# ------------------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_envs": 0}, "n_envs=0"),
        ({"n_envs": 2, "n_uavs": 0}, "n_uavs=0"),
        ({"n_envs": 2, "max_cycles": 0}, "max_cycles=0"),
        ({"n_envs": 2, "threat_speed": 1.5}, "threat_speed=1.5"),
        ({"n_envs": 2, "report_every": 0}, "report_every=0"),
        (
            {"n_envs": 2, "report_every": 2, "report_p_detect": 0.1, "report_p_false_alarm": 0.2},
            "must exceed",
        ),
        ({"n_envs": 2, "report_p_detect": 2.0}, "report_p_detect=2.0"),
        ({"n_envs": 2, "reward": "best"}, "reward='best'"),
        ({"n_envs": 2, "k": 0}, "k=0"),
        ({"n_envs": 2, "reward": "at_least_k", "k": 3}, "k=3 exceeds"),
        ({"n_envs": 2, "reward_weights": {"step_cost": -1.0}}, r"\[.step_cost.\]=-1.0"),
        ({"n_envs": 2, "reward_weights": {"step_cost": "x"}}, r"\[.step_cost.\]=.x."),
        ({"n_envs": 2, "seed": -3}, "seed=-3"),
    ],
)
def test_sim__bad_arguments_raise(kwargs, match):
    with pytest.raises(SimError, match=match):
        BatchSim(box_scenario(), **kwargs)


def test_sim__bad_scenario_raises():
    with pytest.raises(SimError, match="scenario=3"):
        BatchSim(3, 1)  # type: ignore[arg-type]


def test_sim__bad_actions_raise():
    sim = BatchSim(box_scenario(), 2, seed=0)
    with pytest.raises(SimError, match="shape"):
        sim.step(np.zeros((2, 3), dtype=np.int64))
    with pytest.raises(SimError, match="dtype float64"):
        sim.step(np.zeros((2, 2)))
    with pytest.raises(SimError, match=r"actions\[1, 0\]=8"):
        sim.step(np.array([[0, 0], [8, 0]]))
    with pytest.raises(SimError, match="episodes"):
        sim.step(np.zeros((2, 2), dtype=np.int64), episodes=np.ones(3, dtype=bool))
    with pytest.raises(SimError, match="mask"):
        sim.reset_episodes(np.ones(2, dtype=np.int64))
    with pytest.raises(SimError, match="not adjacent"):
        sim.step_to(np.full((2, 2), 14))
    with pytest.raises(SimError, match="next_cells"):
        sim.step_to(np.zeros((2, 2)))


def test_sim__actions_of_inactive_uavs_are_ignored():
    sc = line_scenario([0.0, 0.0])
    sim = BatchSim(sc, 1, n_uavs=2, seed=0)
    sim.step(np.array([[0, 0]]))
    assert sim.done.all()
    sim.step(np.array([[99, -5]]))  # no error: nobody is active


def test_sim__paths_to_actions_errors():
    g = SquareGrid(3, 5)
    with pytest.raises(SimError, match="not adjacent"):
        paths_to_actions(g, [[0, 2]])
    with pytest.raises(SimError, match="outside"):
        paths_to_actions(g, [[0, 99]])
    with pytest.raises(SimError, match="empty"):
        paths_to_actions(g, [])


# ------------------------------------------------------------------------------ open-loop run()


def test_sim__run_equals_step_on_a_risk_free_map():
    g = SquareGrid(3, 5)
    sc = box_scenario(risk=RiskMap.from_kill_probability(g, 0.0), n_uavs=2)
    table = paths_to_actions(g, [UPPER(g), [g.index(1, c) for c in range(5)]])
    a = BatchSim(sc, 7, seed=0, reward_weights={"step_cost": 0.5})
    b = BatchSim(sc, 7, seed=0, reward_weights={"step_cost": 0.5})
    total = np.zeros((7, 2))
    for row in table:
        total += a.step(np.broadcast_to(row, (7, 2)).copy()).reward
    res = b.run(table)
    for name in ("position", "arrived", "active", "exposure", "t", "done"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_allclose(res.reward, total)
    assert res.terminated.all() and res.arrived.all()


def test_sim__run_is_calibrated_and_deterministic():
    sc = box_scenario(n_uavs=3)
    g = sc.grid
    table = paths_to_actions(g, [UPPER(g), UPPER(g), LOWER(g)])
    N = 60_000
    sim = BatchSim(sc, N, seed=9)
    sim.run(table)
    counts = np.bincount(sim.arrived.sum(axis=1), minlength=4) / N
    for k, p in enumerate([0.15, 0.15, 0.35, 0.35]):
        assert within_4_sigma(counts[k], p, N)
    again = BatchSim(sc, N, seed=9)
    again.run(np.broadcast_to(table[:, None, :], (len(table), N, 3)))  # per-episode table
    np.testing.assert_array_equal(again.arrived, sim.arrived)


def test_sim__run_errors():
    sc = box_scenario()
    sim = BatchSim(sc, 2, seed=0)
    with pytest.raises(SimError, match="shape"):
        sim.run(np.zeros((3, 5), dtype=np.int64))
    with pytest.raises(SimError, match="dtype"):
        sim.run(np.zeros((3, 2)))
    with pytest.raises(SimError, match="directions in"):
        sim.run(np.full((3, 2), 8))
    with pytest.raises(SimError, match="static threats"):
        BatchSim(sc, 2, threat_speed=0.5, seed=0).run(np.zeros((3, 2), dtype=np.int64))
