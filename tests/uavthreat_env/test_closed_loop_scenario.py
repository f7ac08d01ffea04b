"""The ``closed-loop`` scenario: registration, a stable map, the decision it poses."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from planners import plan_path
from uavthreat_env import ScenarioError
from uavthreat_env.scenarios import (
    ClosedLoopScenario,
    closed_loop,
    make_scenario,
    scenario_names,
)
from uavthreat_env.scenarios.closed_loop_mission import GATE_A, GATE_B, UNCERTAIN_THREAT


def test_closed_loop_scenario__registered_with_its_defaults():
    assert "closed-loop" in scenario_names()
    sc = make_scenario("closed-loop")
    assert isinstance(sc, ClosedLoopScenario)
    assert (sc.name, sc.n_uavs, sc.launch_interval, sc.loss_evidence) == (
        "closed-loop",
        3,
        4,
        True,
    )
    assert sc.grid.shape == (16, 16) and sc.grid.max_degree == 8
    assert (sc.origin, sc.target, sc.time_limit) == ((15, 15), (0, 0), 64)
    assert sc.risk.model == "latent"
    other = make_scenario("closed-loop", launch_interval=0, loss_evidence=False, n_uavs=2)
    assert (other.launch_interval, other.loss_evidence, other.n_uavs) == (0, False, 2)
    assert other.risk.equals(sc.risk)


def test_closed_loop_scenario__maps_are_stable():
    # the benchmark suites refer to these maps: a change here changes their numbers
    digest = {0: "429ea512fcf046ad", 1: "c11a297555d67ca8"}
    for seed, want in digest.items():
        p = closed_loop(seed=seed).risk.p_kill
        assert hashlib.sha256(p.tobytes()).hexdigest()[:16] == want


def test_closed_loop_scenario__layout():
    sc = closed_loop(seed=3)
    g = sc.grid
    p = sc.risk.p_kill.reshape(16, 16)
    (gr, gc), prior = UNCERTAIN_THREAT
    assert p[gr, gc] == prior == 0.4
    assert p[GATE_A[1]] == 0.0 and all(p[c] == 0.25 for c in GATE_B)
    gates = np.zeros((16, 16), dtype=bool)
    for c in GATE_A + GATE_B:
        gates[c] = True
    wall = np.zeros((16, 16), dtype=bool)
    wall[7:9] = True
    wall &= ~gates
    assert np.all((p[wall] >= 0.85) & (p[wall] < 0.95))
    assert np.all(p[~wall & ~gates] == 0.0)
    # the minimum-risk plan goes through G; with G known to hold the threat, through gate B
    for c in (0.0, 0.05):
        path = plan_path(sc.risk, sc.origin_cell, sc.target_cell, c)
        assert g.index(gr, gc) in path.cells and path.survival == pytest.approx(0.6)
        known = sc.risk.with_p_kill([g.index(gr, gc)], [1.0])
        detour = plan_path(known, sc.origin_cell, sc.target_cell, c)
        assert all(g.index(*b) in detour.cells for b in GATE_B)
        assert detour.survival == pytest.approx(0.5625)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"launch_interval": -1}, "launch_interval=-1"),
        ({"launch_interval": 2.5}, "launch_interval=2.5"),
        ({"loss_evidence": "no"}, "loss_evidence='no'"),
        ({"n_uavs": 0}, "n_uavs=0"),
        ({"seed": None}, "seed=None"),
    ],
)
def test_closed_loop_scenario__bad_parameters(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        make_scenario("closed-loop", **kwargs)


def test_closed_loop_scenario__save_and_load_keeps_its_options(tmp_path):
    from uavthreat_env.scenarios.closed_loop_mission import ClosedLoopScenario
    from uavthreat_env.scenarios.files import load_scenario, save_scenario

    for li, le in [(4, True), (0, False), (7, False)]:
        sc = closed_loop(launch_interval=li, loss_evidence=le)
        save_scenario(sc, tmp_path / "cl.npz")
        back = load_scenario(tmp_path / "cl.npz")
        assert isinstance(back, ClosedLoopScenario)
        assert (back.launch_interval, back.loss_evidence) == (li, le)
        np.testing.assert_array_equal(back.risk.p_kill, sc.risk.p_kill)


@pytest.mark.parametrize(
    "bad",
    [
        {"launch_interval": -1, "loss_evidence": True},
        {"launch_interval": 2},
        [4, True],
        {"launch_interval": 1.5, "loss_evidence": True},
        {"launch_interval": 1, "loss_evidence": 1},
    ],
)
def test_closed_loop_scenario__bad_closed_loop_header_is_refused(tmp_path, bad):
    import json
    import zipfile

    from uavthreat_env.scenarios.files import ScenarioFileError, load_scenario, save_scenario

    save_scenario(closed_loop(), tmp_path / "cl.npz")
    with np.load(tmp_path / "cl.npz") as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["header"]))
    header["closed_loop"] = bad
    arrays["header"] = np.array(json.dumps(header))
    np.savez_compressed(tmp_path / "bad.npz", **arrays)
    assert zipfile.is_zipfile(tmp_path / "bad.npz")
    with pytest.raises(ScenarioFileError, match="closed_loop|launch_interval|loss_evidence"):
        load_scenario(tmp_path / "bad.npz")
