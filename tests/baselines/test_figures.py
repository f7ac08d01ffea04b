"""Tests of baselines.figures: the figures of the experiments (the map figures: test_cli.py)."""

from __future__ import annotations

import pytest

from baselines.figures import plot_convergence
from planners.distributed import MapChange, simulate_async_bellman_ford
from uavthreat_env import RiskMap, SquareGrid


def test_distributed__plot_is_written(tmp_path):
    risk = RiskMap.from_kill_probability(SquareGrid(8, 8), 0.1)
    r = simulate_async_bellman_ford(risk, 0, 0.1, [MapChange(30.0, [9, 10], 0.9)], seed=0)
    out = plot_convergence(r, str(tmp_path / "conv.png"))
    data = (tmp_path / "conv.png").read_bytes()
    assert out.endswith("conv.png") and data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    with pytest.raises(ValueError, match="result="):
        plot_convergence("run", str(tmp_path / "x.png"))
