"""``uavthreat train --observation egocentric``: the CNN and the map-wide networks train on the
egocentric view, the saved model reloads with it, and impossible combinations are refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from baselines.agents import SB3Policy, load_agent
from baselines.networks.planner_vin import PlannerPolicy, PlannerVIN, StandardVIN
from baselines.training.train_config import TrainConfig
from uavthreat.cli.parser import build_parser, main
from uavthreat.cli.train import config_from_args
from uavthreat_env import parallel_env
from uavthreat_env.observations import egocentric_shape

SMALL = ["--set", "rows=6", "--set", "cols=7", "--set", "k=2"]


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _config(*argv: str) -> TrainConfig:
    return config_from_args(build_parser().parse_args(["train", *argv, "--out", "unused"]))


def test_egocentric_is_accepted_by_the_map_wide_policies_and_local_is_refused():
    for policy in ("cnn", "planner-vin", "vin"):
        cfg = _config("--scenario", "tiny", "--policy", policy, "--observation", "egocentric")
        assert (cfg.policy, cfg.sim.observation) == (policy, "egocentric")
        with pytest.raises(ValueError, match="needs observation='grid' or 'egocentric'"):
            _config("--scenario", "tiny", "--policy", policy, "--observation", "local")
    # no --policy: an image observation gets the CNN (ppo) / the planner-vin (imitation)
    assert _config("--scenario", "tiny", "--algo", "ppo", "--observation", "egocentric").policy == (
        "cnn"
    )
    assert _config("--scenario", "tiny", "--observation", "egocentric").policy == "planner-vin"
    with pytest.raises(SystemExit):  # argparse refuses an unknown kind
        _config("--scenario", "tiny", "--observation", "pixels")


@pytest.mark.parametrize(
    ("policy", "extractor"), [("cnn", None), ("planner-vin", PlannerVIN), ("vin", StandardVIN)]
)
def test_dagger_on_the_egocentric_view_trains_saves_and_flies(tmp_path, capsys, policy, extractor):
    out = tmp_path / policy
    argv = ["train", "--scenario", "random-areas", *SMALL, "--policy", policy]
    argv += ["--observation", "egocentric", "--timesteps", "600", "--seed", "0", "--out", str(out)]
    argv += ["--no-progress", "--eval-episodes", "2", "--hp", "maps_per_round=2"]
    argv += ["--hp", "rounds=2"]
    assert main(argv) == 0
    capsys.readouterr()
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["policy"], cfg["sim"]["observation"]) == (policy, "egocentric")
    model, config = load_agent(out)
    g = parallel_env(
        **config.env_kwargs(),
        scenario="random-areas",
        scenario_kwargs={"rows": 6, "cols": 7, "k": 2, "seed": 1_000_000},
    )
    H, W = egocentric_shape(g.scenario.grid)
    assert model.observation_space.shape == (6, H, W)
    fx = model.policy.features_extractor
    if extractor is not None:
        assert isinstance(fx, extractor) and fx.n_rounds == 2 * (6 + 7)  # K of the map
    if policy == "planner-vin":
        assert isinstance(model.policy, PlannerPolicy)
    obs, _ = g.reset(seed=0)
    act, _ = SB3Policy(model, deterministic=True).predict(obs)
    assert 0 <= int(act["uav_0"]) < g.action_space("uav_0").n
    assert np.isfinite(
        model.policy.evaluate_actions(
            torch.as_tensor(obs["uav_0"]["observation"][None]), torch.zeros(1)
        )[1].item()
    )
