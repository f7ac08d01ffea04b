"""monte_carlo on maps whose threats move: the fixed paths flown step by step (the threats move
between steps), against the same paths flown through the PettingZoo environment."""

from __future__ import annotations

import numpy as np

from planners.team.strategies import team_paths
from uavthreat_env import parallel_env
from uavthreat_env.evaluation import episode_seeds, monte_carlo
from uavthreat_env.scenarios import make_scenario
from uavthreat_env.sim import paths_to_actions

MOVING = make_scenario("tiny").replace(threat_speed=0.3)
PATHS = [p.cells for p in team_paths(MOVING.risk, MOVING.origin, MOVING.target, 2, "same", c=1.0)]
PATHS.append(team_paths(MOVING.risk, MOVING.origin, MOVING.target, 1, "same", c=0.0)[0].cells)


def through_the_env(episodes: int, seed: int) -> np.ndarray:
    """Arrival counts of ``PATHS`` flown open loop in the ParallelEnv, episode by episode."""
    table = paths_to_actions(MOVING.grid, PATHS)
    env = parallel_env(
        scenario=MOVING,
        n_uavs=len(PATHS),
        launch_interval=0,
        loss_evidence=False,
        max_cycles=len(table),
    )
    counts = np.zeros(len(PATHS) + 1, dtype=np.int64)
    for s in episode_seeds(seed, episodes):
        _, infos = env.reset(seed=int(s))
        last, k = dict(infos), 0
        while env.agents:
            moves = {a: int(table[k, i]) for i, a in enumerate(env.possible_agents)}
            _, _, _, _, infos = env.step({a: moves[a] for a in env.agents})
            last.update(infos)
            k += 1
        counts[sum(bool(last[a]["reached"]) for a in env.possible_agents)] += 1
    return counts


def z_scores(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Two-sample z of each outcome's frequency (pooled binomial standard error)."""
    na, nb = a.sum(), b.sum()
    p = (a + b) / (na + nb)
    se = np.sqrt(np.maximum(p * (1 - p), 1e-12) * (1 / na + 1 / nb))
    return (a / na - b / nb) / se


def test_monte_carlo__moving_threats_agree_with_the_environment():
    report = monte_carlo(MOVING, PATHS, 20_000, seed=1, progress=False)
    env_counts = through_the_env(3000, seed=5)
    assert report.counts.sum() == 20_000
    assert np.abs(z_scores(report.counts, env_counts)).max() < 4.5
    # the motion is applied: the static map gives other odds on these paths
    static = monte_carlo(MOVING.replace(threat_speed=0.0), PATHS, 20_000, seed=1, progress=False)
    assert np.abs(z_scores(report.counts, static.counts)).max() > 8


def test_monte_carlo__moving_threats_reproduce_by_seed_in_any_batches():
    a = monte_carlo(MOVING, PATHS, 1000, seed=3, progress=False)
    b = monte_carlo(MOVING, PATHS, 1000, seed=3, progress=False)
    assert a.counts.tolist() == b.counts.tolist() and a.mean_flight_time == b.mean_flight_time
    # a last, partial batch flies only its own episodes
    c = monte_carlo(MOVING, PATHS, 1000, seed=3, chunk_size=300, progress=False)
    assert c.counts.sum() == 1000 and c.episodes == 1000
    assert np.abs(z_scores(a.counts, c.counts)).max() < 4.5
