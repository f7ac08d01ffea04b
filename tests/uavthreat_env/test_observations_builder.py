"""The observation kernel and :class:`ObservationBuilder` (uavthreat_env.observations): every
value written, checked against numpy oracles, fresh arrays, the NamedTuples numba takes."""

from __future__ import annotations

import numpy as np
import pytest

from uavthreat_env import RiskMap, Scenario, SimConfig, SquareGrid
from uavthreat_env.grid import HexGrid
from uavthreat_env.observations import (
    GRID_CHANNELS,
    ObservationBuilder,
    ObsInputs,
    ObsLayout,
    _obs_kernel,
    observation_box,
    observations,
)
from uavthreat_env.sim import BatchSim, SimError


def scenario(kind: str = "square", patrols: bool = False) -> Scenario:
    g = SquareGrid(5, 6) if kind == "square" else HexGrid(5, 6)
    p = np.linspace(0.0, 0.6, 30).reshape(5, 6)
    p[2, 2] = 1.0  # an impassable cell, masked
    extra = {"patrols": ((g.index(1, 1), g.index(1, 2)),)} if patrols else {}
    return Scenario(
        g, RiskMap.from_kill_probability(g, p), (4, 0), (0, 5), n_uavs=3, time_limit=20, **extra
    )


def flown(sim: BatchSim, steps: int = 4) -> BatchSim:
    rng = np.random.default_rng(0)
    for _ in range(steps):
        sim.step(rng.integers(0, sim.n_actions, size=(sim.n_envs, sim.n_uavs)))
    return sim


QUERIES = (np.array([0, 1, 1, 2]), np.array([0, 2, 1, 0]))


def grid_oracle(sim: BatchSim, episodes, uavs) -> np.ndarray:
    """The "grid" observation of the module doc, with numpy."""
    g, m = sim.grid, sim.n_uavs
    out = np.zeros((len(episodes), len(GRID_CHANNELS) + 1, g.n_cells), dtype=np.float32)
    ps = sim.belief_p_kill(episodes)
    for j, (e, u) in enumerate(zip(episodes, uavs, strict=True)):
        out[j, 0] = ps[j]
        out[j, 1, sim.position[e, u]] = 1.0
        for i in range(m):
            if i != u and sim.active[e, i]:
                out[j, 2, sim.position[e, i]] = 1.0
        out[j, 3, sim.target] = 1.0
        out[j, 4] = np.float32((u + 1) / m)
    return out.reshape(len(episodes), -1, g.rows, g.cols)


def mask_oracle(sim: BatchSim, episodes, uavs) -> np.ndarray:
    return sim.action_mask(episodes)[np.arange(len(episodes)), uavs].astype(np.int8)


@pytest.mark.parametrize("kind", ["square", "hex"])
@pytest.mark.parametrize(
    "options",
    [{}, {"threat_speed": 0.3}, {"report_every": 2}, {"patrols": True}],
    ids=["shared", "moving", "reports", "patrols"],
)
def test_observations_builder__grid_and_mask_match_numpy(kind, options):
    patrols = options.pop("patrols", False)
    sim = flown(BatchSim(scenario(kind, patrols), 3, config=SimConfig(**options), seed=1))
    eps, uavs = QUERIES
    obs, mask = ObservationBuilder(sim, "grid")(eps, uavs)
    np.testing.assert_array_equal(obs, grid_oracle(sim, eps, uavs))
    np.testing.assert_array_equal(mask, mask_oracle(sim, eps, uavs))


@pytest.mark.parametrize("kind", ["grid", "local", "egocentric"])
@pytest.mark.parametrize("kinematics", ["free", "turn-limited"])
def test_observations_builder__the_box_shape_fresh_arrays_and_observations(kind, kinematics):
    sim = flown(BatchSim(scenario(), 3, config=SimConfig(kinematics=kinematics), seed=2))
    build = ObservationBuilder(sim, kind, 3)
    eps, uavs = QUERIES
    obs, mask = build(eps, uavs)
    box = observation_box(kind, sim.grid, 3, kinematics)
    assert build.shape == box.shape and obs.shape == (4, *box.shape) and obs.dtype == np.float32
    assert box.contains(obs[0]) and mask.shape == (4, sim.n_actions) and mask.dtype == np.int8
    again, mask2 = build(eps, uavs)
    assert not np.shares_memory(obs, again) and not np.shares_memory(mask, mask2)
    np.testing.assert_array_equal(obs, again)
    o2, m2 = observations(sim, list(eps), list(uavs), kind, 3)
    np.testing.assert_array_equal(o2, obs)
    np.testing.assert_array_equal(m2, mask)


def test_observations_builder__the_kernel_takes_its_namedtuples():
    sim = flown(BatchSim(scenario(), 2, seed=3))
    build = ObservationBuilder(sim, "local", 5)
    eps, uavs = np.array([0, 1]), np.array([2, 0])
    expected, expected_mask = build(eps, uavs)
    inputs = ObsInputs(
        sim.p_kill_table, sim.belief_row, sim.position, sim.heading, sim.active,
        sim.neighbors, eps, uavs,
    )  # fmt: skip
    out = np.full((2, build.shape[0]), np.nan, dtype=np.float32)
    mask = np.full((2, sim.n_actions), -1, dtype=np.int8)
    _obs_kernel(ObsLayout(*build._layout), inputs, out, mask)
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(mask, expected_mask)


def test_observations__checks_the_queries():
    sim = BatchSim(scenario(), 2, seed=0)
    obs, mask = observations(sim, np.zeros(0, np.int64), np.zeros(0, np.int64))
    assert obs.shape == (0, 5, 5, 6) and mask.shape == (0, sim.n_actions)
    with pytest.raises(SimError, match=r"episodes has values in \[0, 2\]"):
        observations(sim, [0, 2], [0, 0])
    with pytest.raises(SimError, match="uavs has values"):
        observations(sim, [0], [3])
    with pytest.raises(SimError, match="shapes"):
        observations(sim, [0, 1], [0])
    with pytest.raises(ValueError, match="observation='image'"):
        ObservationBuilder(sim, "image")
