"""The closed-loop mechanisms of BatchSim: loss evidence (Eq. 1) and the staggered launch.

Checked against Bayes' rule / Eq. 1 computed by hand and by uavthreat_env.risk, and Monte
Carlo of a fixed closed-loop rule against its exact outcome distribution (2 UAVs).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env import RiskMap, Scenario, SquareGrid
from uavthreat_env.config import SimConfig
from uavthreat_env.errors import SimError
from uavthreat_env.report import wilson_interval
from uavthreat_env.risk import occupancy_posterior
from uavthreat_env.sim import BatchSim, loss_posterior

from .bad_inputs_cases import BAD, outcome

EAST = 0  # square-8 direction 0 is (0, +1)


def _bayes(p: float, a: float, c: float, k: int = 1) -> float:
    """P(E | k losses) by Bayes' rule, written out."""
    return p * a**k / (p * a**k + (1.0 - p) * c**k)


# ------------------------------------------------------------------ loss_posterior
@pytest.mark.parametrize(
    ("p", "a", "c"),
    [(0.4, 0.81, 0.045), (0.1, 0.5, 0.2), (0.9, 0.3, 0.29), (0.25, 1.0, 0.0), (0.5, 0.2, 0.7)],
)
def test_closed_loop__loss_posterior_is_bayes_and_eq1(p, a, c):
    post = loss_posterior(p, a, c)
    assert post == pytest.approx(_bayes(p, a, c), rel=1e-12)
    # Eq. 1 by uavthreat_env.risk with the loss's reading under the reference prior 1/2
    if c > 0.0:
        eq1 = occupancy_posterior([[p], [a / (a + c)]], prior=0.5)[0]
        assert post == pytest.approx(float(eq1), rel=1e-12)


def test_closed_loop__loss_posterior_edge_cases():
    assert loss_posterior(0.3, 0.0, 0.0) == 0.3  # a loss the model makes impossible
    assert loss_posterior(0.0, 1.0, 0.0) == 1.0  # the truth wins over a certain belief
    assert loss_posterior(0.0, 0.5, 0.5) == 0.0
    assert loss_posterior(1.0, 0.0, 0.4) == 1.0
    assert loss_posterior(0.3, 0.4, 0.4) == pytest.approx(0.3)  # uninformative


# ------------------------------------------------------------------ the simulator
def _corridor(p=0.4, pdt=0.9, pdc=0.05, pks=0.9, cols=3) -> Scenario:
    """1 x cols: origin, a risky cell (general kill model), ..., target."""
    g = SquareGrid(1, cols)
    po, fa = np.zeros(cols), np.zeros(cols)
    po[1], fa[1] = p, pdc  # false detections only in the risky cell: the others are safe
    risk = RiskMap(g, po, pdt, fa, pks)
    return Scenario(g, risk, (0, 0), (0, cols - 1), n_uavs=1)


def test_closed_loop__a_loss_updates_the_belief_by_eq1():
    sc = _corridor()
    a, c = 0.9 * 0.9, 0.9 * 0.05
    sim = BatchSim(sc, n_envs=2000, n_uavs=2, seed=3, loss_evidence=True)
    assert not sim.shared_belief
    res = sim.step(np.full((2000, 2), EAST))
    lost = res.neutralised.sum(axis=1)
    belief = sim.belief_occupancy[sim.belief_row, 1]
    for k in (0, 1, 2):  # two losses in the cell in one step are two reports
        rows = lost == k
        assert rows.any()
        want = 0.4 if k == 0 else _bayes(0.4, a, c, k)
        assert np.allclose(belief[rows], want, rtol=1e-12), k
    np.testing.assert_array_equal(res.report, lost > 0)
    # the other cells are untouched, and P(S) of the observation follows Eq. 2
    others = np.delete(sim.belief_occupancy[sim.belief_row], 1, axis=1)
    assert np.all(others == 0.0)
    ps = sim.belief_p_kill()[:, 1]
    np.testing.assert_allclose(ps, 0.9 * (0.9 * belief + 0.05 * (1.0 - belief)))


def test_closed_loop__no_evidence_without_the_option():
    sim = BatchSim(_corridor(), n_envs=500, n_uavs=2, seed=3)
    assert sim.loss_evidence is False and sim.shared_belief
    res = sim.step(np.full((500, 2), EAST))
    assert res.neutralised.any() and not res.report.any()
    assert np.all(sim.belief_p_kill()[:, 1] == _corridor().risk.p_kill[1])


def test_closed_loop__latent_loss_makes_the_cell_impassable():
    g = SquareGrid(1, 3)
    sc = Scenario(g, RiskMap.from_kill_probability(g, [0.0, 0.5, 0.0]), (0, 0), (0, 2))
    sim = BatchSim(sc, n_envs=400, n_uavs=1, seed=0, loss_evidence=True)
    res = sim.step(np.zeros((400, 1), dtype=np.int64))
    dead = res.neutralised[:, 0]
    assert 0 < dead.sum() < 400
    np.testing.assert_array_equal(sim.belief_p_kill()[:, 1], np.where(dead, 1.0, 0.5))


def test_closed_loop__launch_interval_holds_uavs_in_the_origin():
    g = SquareGrid(1, 5)
    sc = Scenario(g, RiskMap.from_kill_probability(g, np.zeros(5)), (0, 0), (0, 4), n_uavs=3)
    sim = BatchSim(sc, n_envs=2, seed=0, launch_interval=2, reward_weights={"step_cost": 0.5})
    east = np.zeros((2, 3), dtype=np.int64)
    cols = []
    for _ in range(6):
        sim.step(east)
        cols.append(sim.position[0].tolist())
    # UAV i moves first at the step whose count (before it) is 2 i
    assert cols[:5] == [[1, 0, 0], [2, 0, 0], [3, 1, 0], [4, 2, 0], [4, 3, 1]]
    np.testing.assert_array_equal(sim.flight_time[0], [4, 4, 2])
    assert np.all(sim.exposure == 0.0)


def test_closed_loop__waiting_uav_pays_no_step_cost_and_is_not_exposed_again():
    g = SquareGrid(1, 3)
    sc = Scenario(g, RiskMap.from_kill_probability(g, [0.2, 0.0, 0.0]), (0, 0), (0, 2))
    sim = BatchSim(
        sc, n_envs=1, n_uavs=2, seed=1, launch_interval=3, reward_weights={"step_cost": 0.5}
    )
    assert sim.active.all()  # nobody lost in the origin at reset (this seed)
    expo0 = sim.exposure.copy()
    res = sim.step(np.zeros((1, 2), dtype=np.int64))
    assert res.reward[0].tolist() == [-0.5, 0.0]
    assert sim.exposure[0, 1] == expo0[0, 1]
    assert sim.active[0, 1] and sim.position[0, 1] == 0


def test_closed_loop__options_resolve_from_the_scenario_and_the_config():
    from uavthreat_env.scenarios import make_scenario

    sc = make_scenario("closed-loop")
    sim = BatchSim(sc, n_envs=1)
    assert (sim.launch_interval, sim.loss_evidence) == (4, True)
    sim = BatchSim(sc, n_envs=1, config=SimConfig(launch_interval=0, loss_evidence=False))
    assert (sim.launch_interval, sim.loss_evidence) == (0, False)
    assert sim.shared_belief
    plain = BatchSim("tiny", n_envs=1)
    assert (plain.launch_interval, plain.loss_evidence) == (0, False)


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("launch_interval", -1, "launch_interval=-1"),
        ("launch_interval", 1.5, "launch_interval=1.5"),
        ("launch_interval", True, "launch_interval=True"),
        ("launch_interval", 2**63, "launch_interval="),
        ("loss_evidence", 1, "loss_evidence=1"),
        ("loss_evidence", "yes", "loss_evidence='yes'"),
    ],
)
def test_closed_loop__bad_options_are_refused(name, value, match):
    with pytest.raises(SimError, match=match):
        SimConfig(**{name: value})


def test_closed_loop__config_round_trips():
    cfg = SimConfig(launch_interval=3, loss_evidence=True)
    assert SimConfig.from_dict(cfg.to_dict()) == cfg


def test_closed_loop__run_refuses_loss_evidence():
    sim = BatchSim(_corridor(), n_envs=2, seed=0, loss_evidence=True)
    with pytest.raises(SimError, match="loss evidence"):
        sim.run(np.zeros((2, 1), dtype=np.int64))


# ------------------------------------------------------------------ Monte Carlo vs exact
def _two_route_scenario() -> tuple[Scenario, dict]:
    """3 x 5: route A along row 0 through G = (0, 2) (general kill model), route B along
    row 2 through H = (2, 2) (known risk); the middle row is a wall of P(S) = 1 except the
    origin (1, 0) and the target (1, 4), which both routes join."""
    g = SquareGrid(3, 5, connectivity=8)
    po = np.zeros((3, 5))
    pdt = np.ones((3, 5))
    pdc = np.zeros((3, 5))
    pks = np.ones((3, 5))
    po[1, 1:4] = 1.0  # wall
    po[0, 2], pdt[0, 2], pdc[0, 2], pks[0, 2] = 0.4, 0.9, 0.05, 0.9  # G
    po[2, 2] = 0.3  # H, latent
    risk = RiskMap(g, po, pdt, pdc, pks)
    sc = Scenario(g, risk, (1, 0), (1, 4), n_uavs=2, time_limit=20)
    cells = {
        "A": [g.index(1, 0), g.index(0, 1), g.index(0, 2), g.index(0, 3), g.index(1, 4)],
        "B": [g.index(1, 0), g.index(2, 1), g.index(2, 2), g.index(2, 3), g.index(1, 4)],
        "G": g.index(0, 2),
    }
    return sc, cells


def test_closed_loop__monte_carlo_of_a_closed_loop_rule_matches_the_exact_outcome():
    """UAV 0 flies route A; UAV 1 takes off 2 steps later (so UAV 0 has entered G) and flies
    A unless the belief of G rose (a loss there), else B. Exact distribution of arrivals:

    L = P(UAV 0 lost in G) = p a + (1 - p) c; both arrive: p (1-a)^2 + (1-p) (1-c)^2;
    only UAV 0: p (1-a) a + (1-p) (1-c) c; only UAV 1: L s_H; none: L (1 - s_H).
    """
    sc, cells = _two_route_scenario()
    g = sc.grid
    p, a, c, s_h = 0.4, 0.81, 0.045, 0.7
    loss = p * a + (1 - p) * c
    exact = {
        2: p * (1 - a) ** 2 + (1 - p) * (1 - c) ** 2,
        1: p * (1 - a) * a + (1 - p) * (1 - c) * c + loss * s_h,
        0: loss * (1 - s_h),
    }
    only_uav1 = loss * s_h
    B = 20000
    sim = BatchSim(sc, n_envs=B, seed=11, launch_interval=2, loss_evidence=True)
    route = np.zeros(B, dtype=np.int64)  # UAV 1's route: 0 = A, 1 = B (decided at take-off)
    paths = np.array([cells["A"], cells["B"]])
    for t in range(8):
        if t == 2:  # UAV 1 takes off: the closed-loop rule reads the belief of G
            route = (sim.belief_occupancy[sim.belief_row, cells["G"]] > p).astype(np.int64)
        step = np.zeros((B, 2), dtype=np.int64)
        k0 = min(t + 1, 4)
        step[:, 0] = [g.direction_between(paths[0][k0 - 1], paths[0][k0])] * B
        k1 = min(max(t - 2, 0) + 1, 4)
        nb = paths[route]  # (B, 5)
        step[:, 1] = [g.direction_between(int(nb[b, k1 - 1]), int(nb[b, k1])) for b in range(B)]
        sim.step(np.where(sim.active, step, 0))
        if sim.done.all():
            break
    assert sim.done.all()
    arrivals = sim.arrived.sum(axis=1)
    for k, want in exact.items():
        lo, hi = wilson_interval(int((arrivals == k).sum()), B, 0.999)
        assert lo <= want <= hi, (k, want, lo, hi)
    only_1 = int((sim.arrived[:, 1] & ~sim.arrived[:, 0]).sum())
    lo, hi = wilson_interval(only_1, B, 0.999)
    assert lo <= only_uav1 <= hi
    # open loop (UAV 1 always on A) it arrives with P(it survives G) = 1 - L: worse
    lo, hi = wilson_interval(int(sim.arrived[:, 1].sum()), B, 0.999)
    assert 1.0 - loss < lo and lo <= exact[2] + only_uav1 <= hi


# ------------------------------------------------------------------ adapters and bad inputs
def test_closed_loop__every_adapter_passes_the_options_through_simconfig():
    import uavthreat_env
    from uavthreat_env.envs.gym_env import UAVThreatEnv, UAVThreatVectorEnv

    par = uavthreat_env.parallel_env(scenario="closed-loop")
    assert (par.sim.launch_interval, par.sim.loss_evidence) == (4, True)
    par = uavthreat_env.parallel_env(scenario="closed-loop", launch_interval=1, loss_evidence=False)
    assert (par.sim.launch_interval, par.sim.loss_evidence) == (1, False)
    cfg = SimConfig(n_uavs=1, loss_evidence=True, launch_interval=2)
    gym = UAVThreatEnv("tiny", config=cfg)
    assert (gym.sim.launch_interval, gym.sim.loss_evidence) == (2, True)
    vec = UAVThreatVectorEnv(3, "tiny", config=cfg)
    assert (vec.sim.launch_interval, vec.sim.loss_evidence) == (2, True)
    assert vec.sim.n_envs == 3 and not vec.sim.shared_belief


@settings(max_examples=examples(120), deadline=None)
@given(arg=st.sampled_from(["launch_interval", "loss_evidence"]), bad=BAD)
def test_closed_loop__bad_option_values_through_the_environment(arg, bad):
    import uavthreat_env

    category, value = bad
    outcome(
        "parallel_env(closed-loop options)",
        category,
        lambda: uavthreat_env.parallel_env(scenario="closed-loop", **{arg: value}),
        [arg],
    )


def test_closed_loop__a_loss_to_a_known_patrol_teaches_nothing():
    g = SquareGrid(1, 3)
    # a patrol always in cell 1, which kills half the UAVs that enter (P(S|D) = 0.5)
    risk = RiskMap(g, [0.0, 0.3, 0.0], 1.0, 0.0, [1.0, 0.5, 1.0])
    sc = Scenario(g, risk, (0, 0), (0, 2), patrols=((1,),))
    sim = BatchSim(sc, n_envs=200, seed=0, loss_evidence=True)
    res = sim.step(np.zeros((200, 1), dtype=np.int64))
    assert 0 < res.neutralised.sum() < 200 and not res.report.any()
    assert np.all(sim.belief_occupancy[sim.belief_row, 1] == 0.3)
