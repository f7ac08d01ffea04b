"""Tests of baselines.figures: the figures of the experiments (the map figures: test_cli.py)."""

from __future__ import annotations

import pytest

from planners.distributed import MapChange, simulate_async_bellman_ford
from uavthreat.experiments.figures import plot_convergence
from uavthreat_env import RiskMap, SquareGrid


def test_distributed__plot_is_written(tmp_path):
    risk = RiskMap.from_kill_probability(SquareGrid(8, 8), 0.1)
    r = simulate_async_bellman_ford(risk, 0, 0.1, [MapChange(30.0, [9, 10], 0.9)], seed=0)
    out = plot_convergence(r, str(tmp_path / "conv.png"))
    data = (tmp_path / "conv.png").read_bytes()
    assert out.endswith("conv.png") and data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    with pytest.raises(ValueError, match="result="):
        plot_convergence("run", str(tmp_path / "x.png"))


def test_figures__plot_comparison_draws_what_each_strategy_has(tmp_path):
    # a changing map flown with no episodes has paths but no outcome: the map panel only
    from dataclasses import replace

    from uavthreat.experiments.comparison import compare_strategies
    from uavthreat.experiments.figures import plot_comparison
    from uavthreat_env.scenario import MapEvent
    from uavthreat_env.scenarios import barrier

    sc = barrier(rows=8, cols=8, band_rows=2, seed=0)
    dynamic = replace(sc, events=(MapEvent(sc.risk.with_p_kill([9], 0.9), step=1),))
    results = compare_strategies(dynamic, 2, 1, 0, strategies=["same", "disjoint"])
    assert all(r.paths is not None and r.exact is None and r.monte_carlo is None for r in results)
    fig = plot_comparison(dynamic, results, 1, out=tmp_path / "c.png")
    ax_map, ax_bar = fig.axes[:2]
    assert len(ax_map.get_lines()) >= 4 and not ax_bar.patches  # paths drawn, no bars
    static = compare_strategies(sc, 2, 1, 0, strategies=["same", "disjoint"])
    fig = plot_comparison(sc, static, 1)
    assert len(fig.axes[1].patches) == 2 * 3  # exact bars: 2 strategies x (0, 1, 2 arrive)
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
