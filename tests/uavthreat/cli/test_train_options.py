"""``uavthreat train``'s simulation options: one name per setting, ``--sim KEY=VALUE`` for every
SimConfig field, and one mapping from options to the SimConfig for both engines."""

from __future__ import annotations

import pytest

from baselines.training.rllib_engine import RLLIB_SIM
from baselines.training.train_config import TRAIN_SIM
from tests.uavthreat.cli.errors import one_error_line
from uavthreat.cli import parser as cli
from uavthreat.cli.train import config_from_args, rllib_config_from_args

BASE = ["train", "--scenario", "tiny", "--out", "unused"]


def parse(*extra: str):
    return cli.build_parser().parse_args([*BASE, *extra])


def test_train_options__defaults_are_the_engines():
    sb3 = config_from_args(parse()).sim
    assert sb3.reward_weights == TRAIN_SIM.reward_weights
    assert sb3.progress_potential == "hops" and sb3.max_cycles is None
    rllib = rllib_config_from_args(parse("--engine", "rllib")).sim
    # an option left out keeps the engine's default (RLlib: a step cost, no shaping)
    assert rllib.reward_weights == RLLIB_SIM.reward_weights
    assert rllib.observation == "local" and rllib.n_uavs == 1


def test_train_options__weights_and_potential_have_a_name_each():
    sim = config_from_args(
        parse(
            "--progress-reward", "0.3", "--progress-potential", "risk",
            "--exposure-cost", "0", "--step-cost", "0.02",
        )
    ).sim  # fmt: skip
    assert sim.progress_potential == "risk"
    assert dict(sim.reward_weights) == {
        "arrival": 1.0,
        "step_cost": 0.02,
        "progress": 0.3,
        "exposure": 0.0,
    }
    # the same options give the same SimConfig fields on RLlib
    rl = rllib_config_from_args(parse("--engine", "rllib", "--step-cost", "0.02")).sim
    assert rl.reward_weights["step_cost"] == 0.02


def test_train_options__sim_sets_any_simconfig_field():
    cfg = config_from_args(
        parse(
            "--sim",
            "kinematics=turn-limited",
            "--sim",
            "threat_speed=0.1",
            "--sim",
            "report_every=5",
        )
    )
    assert cfg.sim.kinematics == "turn-limited" and cfg.sim.threat_speed == 0.1
    assert cfg.sim.report_every == 5
    arrival = config_from_args(parse("--sim", 'reward_weights={"arrival": 2}'))
    assert arrival.sim.reward_weights["arrival"] == 2.0
    assert arrival.sim.reward_weights["progress"] == TRAIN_SIM.reward_weights["progress"]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--sim", "bogus=1"], "'bogus' is not a simulation option"),
        (["--sim", "n_uavs=3"], "give it as --n-uavs instead"),
        (["--sim", "progress_potential=risk"], "--progress-potential"),
        (["--sim", 'reward_weights={"step_cost": 1}'], "as --step-cost instead"),
        (["--sim", "kinematics=sideways"], "kinematics='sideways'"),
        (["--sim", "threat_speed=2"], "threat_speed=2"),
        (["--sim", "threat_speed=0.1", "--sim", "threat_speed=0.2"], "given twice"),
        (["--sim", "gamma=0.9"], r"give it as --hp gamma=VALUE instead"),
        (["--progress", "risk"], "ambiguous option"),  # the kind is --progress-potential
        (["--progress-reward", "-1"], "negative"),
    ],
)
def test_train_options__bad_options_are_one_line(tmp_path, capsys, extra, words):
    argv = ["train", "--scenario", "tiny", "--timesteps", "8", "--out", str(tmp_path), *extra]
    line = one_error_line(capsys, argv)
    assert words in line, line
    assert not list(tmp_path.iterdir())  # refused before anything is written
