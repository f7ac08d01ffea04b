"""Smoke tests of the examples: each runs with ``--smoke`` (tiny budgets) and must finish and
report what it did. RLlib's example runs in .venv-ray (tests/ray/test_examples_rllib.py)."""

from __future__ import annotations

import re

import pytest

from .run_example import run_example


def test_examples__gymnasium_vector_every_autoreset_mode():
    out = run_example("gymnasium_vector.py")
    for mode in ("NEXT_STEP", "SAME_STEP", "DISABLED"):
        m = re.search(rf"{mode}\s+episodes\s+(\d+)", out)
        assert m and int(m.group(1)) > 0, out


def test_examples__gymnasium_vector_counts_every_episode():
    """More than RecordEpisodeStatistics' 100 returns: the count is the episodes' own."""
    out = run_example("gymnasium_vector.py", "--num-envs", "32", "--steps", "150")
    for mode in ("NEXT_STEP", "SAME_STEP", "DISABLED"):
        m = re.search(rf"{mode}\s+episodes\s+(\d+)\s+mean return of the last (\d+)", out)
        assert m and int(m.group(1)) > 100 and int(m.group(2)) == 100, out


def test_examples__supersuit_sb3_ppo():
    out = run_example("supersuit_sb3_ppo.py")
    assert "slots 6" in out  # 2 copies x 3 UAVs, each UAV one SB3 slot


def test_examples__tianshou_collector():
    out = run_example("tianshou_collect.py")
    m = re.search(r"episodes (\d+)", out)
    assert m and int(m.group(1)) >= 4, out


def test_examples__torchrl_gym_env_and_action_mask():
    out = run_example("torchrl_gym_env.py")
    for name, batch in (("GymEnv + ActionMask", "()"), ("GymEnv(num_envs=2)", "(2,)")):
        m = re.search(rf"{re.escape(name)}.*batch {re.escape(batch)}.*episodes ended (\d+)", out)
        assert m and int(m.group(1)) > 0, out


@pytest.mark.parametrize("env", ["native", "pettingzoo"])
def test_examples__torchrl_mappo(env):
    out = run_example("torchrl_mappo.py", "--env", env)
    assert "iteration 1:" in out, out
