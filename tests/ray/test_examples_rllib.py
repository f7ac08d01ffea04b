"""Smoke test of examples/rllib_ppo.py (RLlib's ParallelPettingZooEnv wrapper, PPO)."""

from __future__ import annotations

from tests.examples.run_example import run_example


def test_examples__rllib_ppo():
    out = run_example("rllib_ppo.py", timeout=500)
    assert "iteration 0:" in out and "uav_0" in out, out
