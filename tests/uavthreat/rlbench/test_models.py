"""The benchmark of trained models (``uavthreat benchmark-rl --model``) on its missions."""

from __future__ import annotations

from uavthreat.cli.parser import main
from uavthreat.rlbench.models import benchmark


def test_benchmark__rebuilds_map_wide_networks_and_flies_batched_runs(tmp_path):
    """A planner network trained on the 5x7 tiny map flies the 30x30 missions (it had raised
    IndexError), and a batched-PPO model.pt run is benchmarked as `evaluate` flies it."""
    runs = {
        "dagger": ["--algo", "dagger", "--timesteps", "300"],
        "ppo": ["--algo", "ppo", "--timesteps", "256", "--n-episodes", "4"],
    }
    dirs = []
    for name, args in runs.items():
        out = tmp_path / name
        argv = ["train", "--scenario", "tiny", *args, "--eval-episodes", "2", "--out", str(out)]
        assert main([*argv, "--no-progress"]) == 0
        dirs.append(str(out))
    rows = benchmark(dirs, episodes=2, batches=2, sampled=False, eval_seeds=(1_000_000, 1_000_004))
    flown = {(r["mission"].split(",")[0], r["policy"]) for r in rows}
    for d in dirs:
        for mission in ("paper (§8)", "held-out maps 1000000:1000004"):
            assert any(m == mission and d in p for m, p in flown), (mission, d, flown)
    assert all(r["episodes"] == 2 for r in rows)  # episodes over all batches
