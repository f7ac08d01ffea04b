"""The UAVs' own sensor (``SimConfig.sensor_radius``): the Eq. 1 update of a sensed cell by
hand, the footprint is the grid's distance, certain sensors reveal the truth, the draw
frequencies of D, and bad values refused."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from uavthreat_env import RiskMap, Scenario, SimConfig
from uavthreat_env.errors import SimError
from uavthreat_env.rewards import hop_distance
from uavthreat_env.scenarios.common import make_grid
from uavthreat_env.sim import BatchSim
from uavthreat_env.sim_evidence import make_sensor, sensor_footprint

GRIDS = ("square8", "square4", "hex")
STAY = {"square8": 6, "square4": 3, "hex": 4}  # a direction off the grid from the origin (0, 0)


def uniform_map(
    kind: str, rows: int, cols: int, p: float, clear: tuple[int, ...] = (), **rates: float
) -> Scenario:
    """P(E) = ``p`` everywhere but the origin (0, 0), the target (the last cell) and ``clear``."""
    g = make_grid(kind, rows, cols, 1.0)
    pe = np.full(g.n_cells, p)
    pe[[0, g.n_cells - 1, *clear]] = 0.0
    risk = RiskMap(
        g,
        p_occupied=pe,
        p_detect_given_threat=rates.get("pdt", 1.0),
        p_detect_given_clear=rates.get("pdc", 0.0),
        p_kill_given_detect=rates.get("pks", 1.0),
    )
    return Scenario(g, risk, (0, 0), (rows - 1, cols - 1))


def within(grid, cells, radius: int) -> np.ndarray:
    """(n,) bool: cells within ``radius`` moves of any of ``cells`` (breadth-first oracle)."""
    out = np.zeros(grid.n_cells, dtype=bool)
    for c in cells:
        d = hop_distance(grid.neighbors, int(c))
        out |= (d >= 0) & (d <= radius)
    return out


def posterior(p: float, readings: list[bool], pd: float, pf: float) -> float:
    """Bayes' rule by hand: P(E | readings) from P(E) = p, reading D with P(D|E) = pd and
    P(D|~E) = pf, independent given E."""
    like_e = np.prod([pd if d else 1.0 - pd for d in readings])
    like_c = np.prod([pf if d else 1.0 - pf for d in readings])
    return float(p * like_e / (p * like_e + (1.0 - p) * like_c))


# ------------------------------------------------------------------ the footprint
@pytest.mark.parametrize("kind", GRIDS)
@pytest.mark.parametrize("radius", [1, 2, 3])
def test_sensing__footprint_is_the_grids_distance(kind, radius):
    g = make_grid(kind, 6, 7, 1.0)
    sensor = make_sensor(g, radius, 0.9, 0.1)
    cells = np.arange(g.n_cells)
    reach, inside = sensor_footprint(sensor, cells)
    for c in cells:
        got = np.zeros(g.n_cells, dtype=bool)
        got[reach[c][inside[c]]] = True
        np.testing.assert_array_equal(got, within(g, [c], radius), err_msg=f"cell {c}")
        assert len(set(reach[c][inside[c]].tolist())) == int(inside[c].sum())  # once each


# ------------------------------------------------------------------ Eq. 1 by hand
@pytest.mark.parametrize("kind", GRIDS)
def test_sensing__one_then_two_readings_are_eq1_by_hand(kind):
    pd, pf, p = 0.8, 0.3, 0.4
    sc = uniform_map(kind, 4, 6, p)
    sim = BatchSim(sc, 1, seed=3, sensor_radius=2, sensor_p_detect=pd, sensor_p_false_alarm=pf)
    reach, inside = sensor_footprint(sim.sensor, np.array([0]))
    reach, inside = reach[0], inside[0]
    readings: dict[int, list[bool]] = {int(c): [] for c in reach[inside]}
    seen = set()
    for t in range(2):  # at reset, then after a step in which the UAV stays (a move off the grid)
        rng = copy.deepcopy(sim.rng)  # the sensor's draws are the first of sim.rng
        u = rng.random(reach.shape)
        if t == 0:
            sim.reset()
        else:
            sim.step(np.array([[STAY[kind]]]))
        assert sim.position[0, 0] == 0
        present = sim.truth[0] > 0
        for c, ui, ok in zip(reach, u, inside, strict=True):
            if ok:
                d = bool(ui < (pd if present[c] else pf))
                readings[int(c)].append(d)
                seen.add(d)
        for c, rs in readings.items():
            prior = float(sc.risk.p_occupied[c])
            assert sim.belief_occupancy[0, c] == pytest.approx(
                posterior(prior, rs, pd, pf), rel=1e-12, abs=1e-15
            ), (c, rs)
    assert seen == {True, False}  # both a reading D and a reading ~D were checked
    # cells out of reach keep their prior exactly
    out = ~within(sc.grid, [0], 2)
    np.testing.assert_array_equal(sim.belief_occupancy[0, out], sc.risk.p_occupied[out])
    # P(S) from the new P(E) by Eq. 2
    b = sim.belief_occupancy[0]
    r = sc.risk
    eq2 = r.p_kill_given_detect * (r.p_detect_given_threat * b + r.p_detect_given_clear * (1 - b))
    np.testing.assert_allclose(sim.belief_p_kill([0])[0], eq2, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind", GRIDS)
def test_sensing__cells_outside_the_radius_are_unchanged(kind):
    sc = uniform_map(kind, 9, 9, 0.3, pdt=0.9, pdc=0.05, pks=0.5)
    sim = BatchSim(sc, 1, seed=1, sensor_radius=1, sensor_p_detect=0.7, sensor_p_false_alarm=0.2)
    visited = [0]  # the origin, read at reset
    rng = np.random.default_rng(0)
    for _ in range(6):
        legal = np.flatnonzero(sim.action_mask()[0, 0])
        sim.step(np.array([[rng.choice(legal)]]))
        if not sim.active[0, 0]:
            break
        visited.append(int(sim.position[0, 0]))
    assert visited
    out = ~within(sc.grid, visited, 1)
    np.testing.assert_array_equal(sim.belief_occupancy[0, out], sc.risk.p_occupied[out])
    sensed = within(sc.grid, visited, 1) & (sc.risk.p_occupied > 0)
    assert np.all(sim.belief_occupancy[0, sensed] != sc.risk.p_occupied[sensed])


@pytest.mark.parametrize("kind", GRIDS)
def test_sensing__a_certain_sensor_makes_the_belief_the_truth(kind):
    sc = uniform_map(kind, 7, 8, 0.5)
    sim = BatchSim(sc, 64, seed=2, sensor_radius=2, sensor_p_detect=1.0, sensor_p_false_alarm=0.0)
    np.testing.assert_array_equal(sim.belief_occupancy[:, 0], 0.0)  # read at reset already
    sim.step(np.full((64, 1), STAY[kind]))
    reach = within(sc.grid, [0], 2)
    truth = (sim.truth[:, reach] > 0).astype(np.float64)
    np.testing.assert_array_equal(sim.belief_occupancy[:, reach], truth)
    np.testing.assert_array_equal(
        sim.belief_occupancy[:, ~reach], sim.scenario.risk.p_occupied[None, ~reach].repeat(64, 0)
    )


def test_sensing__the_team_shares_the_belief():
    sc = uniform_map("square8", 6, 6, 0.5, clear=(7,))  # (1, 1) is clear: UAV 0 survives it
    sim = BatchSim(
        sc,
        1,
        2,
        seed=4,
        sensor_radius=1,
        sensor_p_detect=1.0,
        sensor_p_false_alarm=0.0,
        launch_interval=3,
    )
    sim.step(np.array([[1, 1]]))  # UAV 0 flies south-east to (1, 1); UAV 1 waits in the origin
    assert sim.position[0].tolist() == [sc.grid.index(1, 1), 0]
    reach = within(sc.grid, [sc.grid.index(1, 1)], 1)
    np.testing.assert_array_equal(sim.belief_occupancy[0, reach], sim.truth[0, reach] > 0)


# ------------------------------------------------------------------ the draws
@pytest.mark.parametrize(("pd", "pf"), [(0.7, 0.2), (0.95, 0.4)])
def test_sensing__draw_frequency_of_D_matches_the_rates(pd, pf):
    p = 0.5
    sc = uniform_map("square8", 3, 5, p)
    B = 4000
    sim = BatchSim(sc, B, seed=11, sensor_radius=2, sensor_p_detect=pd, sensor_p_false_alarm=pf)
    cells = np.flatnonzero(within(sc.grid, [0], 2) & (sc.risk.p_occupied > 0))
    after = sim.belief_occupancy[:, cells]
    if_d, if_not = posterior(p, [True], pd, pf), posterior(p, [False], pd, pf)
    d = np.isclose(after, if_d, rtol=1e-12)
    assert np.all(d | np.isclose(after, if_not, rtol=1e-12))  # one reading each
    present = sim.truth[:, cells] > 0
    for mask, rate in ((present, pd), (~present, pf)):
        n = int(mask.sum())
        k = int(d[mask].sum())
        assert n > 1000
        assert abs(k - n * rate) <= 4.0 * np.sqrt(n * rate * (1.0 - rate)), (k, n, rate)


def test_sensing__off_by_default_and_config_round_trips():
    cfg = SimConfig()
    assert cfg.sensor_radius == 0
    assert not {"sensor_radius", "sensor_p_detect", "sensor_p_false_alarm"} & set(cfg.to_dict())
    on = SimConfig(sensor_radius=2, sensor_p_detect=0.8, sensor_p_false_alarm=0.05)
    assert on.to_dict()["sensor_radius"] == 2
    assert SimConfig.from_dict(on.to_dict()) == on
    sim = BatchSim(uniform_map("square8", 3, 3, 0.5), 2, seed=0)
    assert sim.sensor is None and sim.shared_belief


# ------------------------------------------------------------------ bad values
@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"sensor_radius": -1}, r"sensor_radius=-1 is out of range"),
        ({"sensor_radius": 1.5}, r"sensor_radius=1\.5 is not an integer"),
        ({"sensor_radius": True}, r"sensor_radius=True is not an integer"),
        ({"sensor_radius": 101}, r"sensor_radius=101 is out of range"),
        ({"sensor_p_detect": 1.2}, r"sensor_p_detect"),
        ({"sensor_p_false_alarm": float("nan")}, r"sensor_p_false_alarm"),
        ({"sensor_p_detect": "0.9"}, r"sensor_p_detect"),
        (
            {"sensor_radius": 2, "sensor_p_detect": 0.3, "sensor_p_false_alarm": 0.3},
            r"sensor_p_detect=0\.3 must exceed sensor_p_false_alarm=0\.3",
        ),
    ],
)
def test_sensing__bad_values_are_refused(options, match):
    with pytest.raises(SimError, match=match):
        SimConfig(**options)
    with pytest.raises(ValueError, match=match):
        BatchSim(uniform_map("square8", 3, 3, 0.5), 1, **options)


def test_sensing__rates_without_a_sensor_are_not_checked_against_each_other():
    assert SimConfig(sensor_p_detect=0.1, sensor_p_false_alarm=0.5).sensor_radius == 0


def test_sensing__a_lost_uav_senses_nothing():
    sc = uniform_map("square8", 4, 5, 0.5)
    pe = np.array(sc.risk.p_occupied)
    pe[1] = 0.9  # (0, 1): a likely threat, which kills the UAVs entering it (latent model)
    sc = Scenario(sc.grid, RiskMap.from_kill_probability(sc.grid, pe), (0, 0), (3, 4))
    sim = BatchSim(sc, 64, seed=0, sensor_radius=1, sensor_p_detect=0.9, sensor_p_false_alarm=0.1)
    far = [sc.grid.index(0, 2), sc.grid.index(1, 2)]  # in reach of (0, 1), not of the origin
    np.testing.assert_array_equal(sim.belief_occupancy[:, far], 0.5)
    res = sim.step(np.zeros((64, 1), dtype=np.int64))  # east, into the threat
    lost = res.neutralised[:, 0]
    assert lost.any() and not lost.all()
    np.testing.assert_array_equal(sim.belief_occupancy[lost][:, far], 0.5)
    assert not res.report[lost].any() and res.report[~lost].all()
    assert np.all(sim.belief_occupancy[~lost][:, far] != 0.5)


def test_sensing__an_uncertain_sensor_never_makes_a_cell_impassable():
    # UAV 1 waits in the origin for 30 steps, UAV 2 for 60: ~90 readings of each cell around it
    sc = uniform_map("square8", 4, 4, 0.5)
    sim = BatchSim(
        sc,
        16,
        3,
        seed=5,
        sensor_radius=1,
        sensor_p_detect=0.95,
        sensor_p_false_alarm=0.05,
        launch_interval=30,
        max_cycles=61,
    )
    for _ in range(60):
        sim.step(np.zeros((16, 3), dtype=np.int64))
    reach = within(sc.grid, [0], 1) & (sc.risk.p_occupied > 0)
    present = sim.truth[:, reach] > 0
    b = sim.belief_occupancy[:, reach]
    assert np.all(b[present] < 1.0) and np.all(b[present] > 1.0 - 1e-9)
    assert np.all(b[~present] < 1e-9)


def test_sensing__reads_the_field_after_the_threats_moved():
    # moving threats: the reading is of the field the UAV flies next, after this step's motion
    sc = uniform_map("square8", 6, 6, 0.5)
    sim = BatchSim(
        sc,
        32,
        seed=6,
        threat_speed=0.9,
        sensor_radius=2,
        sensor_p_detect=1.0,
        sensor_p_false_alarm=0.0,
    )
    for _ in range(3):
        sim.step(np.full((32, 1), STAY["square8"]))
        reach = within(sc.grid, [0], 2)
        live = sim.active[:, 0]
        assert live.any()
        np.testing.assert_array_equal(
            sim.belief_occupancy[live][:, reach], (sim.truth[live][:, reach] > 0).astype(float)
        )
