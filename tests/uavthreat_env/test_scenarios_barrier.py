"""Tests of uavthreat_env.scenarios.threat_band: the ``barrier`` scenario."""

from __future__ import annotations

import numpy as np
import pytest

from planners import plan_path
from uavthreat_env.scenario import ScenarioError
from uavthreat_env.scenarios import barrier, make_scenario, scenario_names


def test_barrier__registered_and_seeded():
    assert "barrier" in scenario_names()
    a, b = make_scenario("barrier", seed=3), make_scenario("barrier", seed=3)
    assert a.name == "barrier" and np.array_equal(a.risk.p_kill, b.risk.p_kill)
    assert not np.array_equal(a.risk.p_kill, make_scenario("barrier", seed=4).risk.p_kill)


@pytest.mark.parametrize("grid", ["square8", "square4", "hex"])
def test_barrier__every_route_crosses_the_band(grid):
    sc = barrier(rows=12, cols=12, band_rows=2, p_low=0.1, p_high=0.2, seed=1, grid=grid)
    band = sc.grid.as_image(sc.risk.p_kill)[5:7]
    assert np.all(band >= 0.1) and np.all(band < 0.2)
    assert np.count_nonzero(sc.risk.p_kill) == 2 * 12
    # even the safest route enters at least band_rows band cells
    best = plan_path(sc.risk, sc.origin, sc.target)
    assert best.survival <= (1 - 0.1) ** 2 + 1e-12


def test_barrier__model_and_bad_arguments():
    assert barrier(model="independent").risk.model == "independent"
    with pytest.raises(ScenarioError, match="band_rows=0"):
        barrier(band_rows=0)
    with pytest.raises(ScenarioError, match="p_high=1.0"):
        barrier(p_high=1.0)
    with pytest.raises(ScenarioError, match="model="):
        barrier(model="other")
