"""The global state for centralised training (uavthreat_env.observations.batched_state, one
implementation behind ``global_state``, ``ParallelEnv.state()`` and TorchRL's ``"state"``)."""

from __future__ import annotations

import numpy as np
import pytest

from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.observations import batched_state, global_state, state_space
from uavthreat_env.sim import BatchSim, SimError

from .test_observations_egocentric import scenario


@pytest.mark.parametrize("kind", ["square", "hex"])
def test_state__planes_are_belief_target_and_each_flying_uav(kind):
    sc = scenario(kind, n_uavs=3)
    g = sc.grid
    sim = BatchSim(sc, 2, seed=0)
    sim.reset(0)
    sim.position[1] = [g.index(1, 1), g.index(2, 3), g.index(0, 0)]
    sim.active[1, 2] = False  # a finished UAV leaves its plane empty
    st = batched_state(sim)
    assert st.shape == (2, 5, g.rows, g.cols) and state_space(g, 3).contains(st[1])
    for b in range(2):
        np.testing.assert_array_equal(st[b, 0].ravel(), sim.belief_p_kill_of(b).astype(np.float32))
        tgt = np.zeros(g.n_cells, np.float32)
        tgt[sim.target] = 1.0
        np.testing.assert_array_equal(st[b, 1].ravel(), tgt)
        for i in range(3):
            plane = np.zeros(g.n_cells, np.float32)
            if sim.active[b, i]:
                plane[sim.position[b, i]] = 1.0
            np.testing.assert_array_equal(st[b, 2 + i].ravel(), plane)
        np.testing.assert_array_equal(global_state(sim, b), st[b])
    np.testing.assert_array_equal(batched_state(sim, np.array([1]))[0], st[1])


def test_state__env_state_and_bad_episode():
    e = parallel_env(scenario=scenario(n_uavs=2))
    e.reset(seed=0)
    np.testing.assert_array_equal(e.state(), batched_state(e.sim)[0])
    with pytest.raises(SimError, match="b=1"):
        global_state(e.sim, 1)
