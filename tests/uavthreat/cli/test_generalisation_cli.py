"""``uavthreat evaluate`` on maps unlike the training maps (``--set`` with ``--eval-seeds``,
``--map-set``, ``--sim``, ``--vin-rounds``) and the turn-limited imitation recipe of
``uavthreat train --sim kinematics=turn-limited`` (smoke runs on small maps)."""

from __future__ import annotations

import json

import pytest
import torch

from baselines.agents import load_agent
from baselines.networks.heading_vin import HeadingPlannerVIN
from baselines.networks.planner_vin import PlannerVIN, QHead
from uavthreat.cli.parser import build_parser, main
from uavthreat.cli.train import config_from_args, resolve_defaults

SMALL = ["--set", "rows=10", "--set", "cols=10", "--set", "k=2"]
QUICK = ["--no-progress", "--eval-episodes", "4", "--hp", "maps_per_round=4", "--hp", "rounds=2"]


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _train_args(*argv: str):
    return build_parser().parse_args(["train", *argv, "--out", "unused"])


@pytest.fixture(scope="module")
def free_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("free") / "run"
    argv = ["train", "--scenario", "random-areas", *SMALL, "--timesteps", "1500", "--seed", "1"]
    assert main(argv + ["--out", str(out), *QUICK]) == 0
    return out


def test_turn_limited_defaults_are_the_heading_aware_imitation_recipe():
    for team in ("1", "3"):
        args = _train_args("--scenario", "random-areas", "--n-uavs", team)
        args.sim_params = [("kinematics", "turn-limited")]
        d = resolve_defaults(args)
        assert (d["algo"], d["policy"], d["observation"]) == ("dagger", "planner-vin", "grid")
    args = _train_args("--scenario", "random-areas", "--sim", "kinematics=turn-limited")
    config = config_from_args(args)
    assert config.sim.kinematics == "turn-limited" and config.policy == "planner-vin"
    with pytest.raises(ValueError, match="heading-aware network"):
        config_from_args(
            _train_args(
                "--scenario", "random-areas", "--sim", "kinematics=turn-limited",
                "--policy", "team-planner-vin", "--n-uavs", "2",
            )
        )  # fmt: skip


def test_turn_limited_run_trains_the_heading_network_and_evaluates(tmp_path, capsys):
    out = tmp_path / "tl"
    argv = ["train", "--scenario", "random-areas", *SMALL, "--sim", "kinematics=turn-limited"]
    argv += ["--timesteps", "1500", "--seed", "0", "--out", str(out), *QUICK]
    assert main(argv) == 0
    model, config = load_agent(out)
    assert isinstance(model.policy.features_extractor, HeadingPlannerVIN)
    assert isinstance(model.policy.action_net, QHead)
    assert config.sim.kinematics == "turn-limited"
    capsys.readouterr()
    code = main(
        ["evaluate", "--model", str(out), "--eval-seeds", "3000000:3000003", "--episodes", "3"]
        + ["--set", "rows=14", "--set", "cols=13", "--json"]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"]["episodes"] == 3
    # the kinematics are the model's: another is refused
    code = main(["evaluate", "--model", str(out), "--sim", "kinematics=free", "--episodes", "2"])
    assert code == 2
    assert "kinematics" in capsys.readouterr().err


def test_evaluate__set_with_eval_seeds_changes_the_generator_and_rebuilds_the_network(
    free_run, capsys
):
    capsys.readouterr()
    code = main(
        ["evaluate", "--model", str(free_run), "--eval-seeds", "3000000:3000004"]
        + ["--episodes", "4", "--set", "rows=20", "--set", "cols=20", "--json"]
        + ["--vin-rounds", "fixed-point", "--sim", "max_cycles=80"]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"]["episodes"] == 4
    assert summary["model"]["mean_steps"] <= 80  # --sim max_cycles applies
    from baselines.resize import resize_policy
    from uavthreat_env.observations import observation_box
    from uavthreat_env.scenarios import random_areas

    model, _ = load_agent(free_run)
    assert isinstance(model.policy.features_extractor, PlannerVIN)
    box = observation_box("grid", random_areas(20, 20, k=2, seed=0).grid)
    assert resize_policy(model, box).policy.features_extractor.n_rounds == 2 * (20 + 20)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--set", "rows=20"], "--set needs --scenario"),
        (["--sim", "no_such=1"], "not a simulation option"),
        (["--sim", "threat_speed=-1"], "threat_speed"),
        (["--eval-seeds", "3000000:3000002", "--set", "seed=4"], "seed"),
        (["--map-set", "in-distribution", "--eval-seeds", "3000000:3000002"], "map set"),
    ],
)
def test_evaluate__bad_generalisation_options_fail_in_one_line(free_run, capsys, argv, message):
    capsys.readouterr()
    assert main(["evaluate", "--model", str(free_run), "--episodes", "2", *argv]) == 2
    assert message in capsys.readouterr().err


def test_evaluate__a_square8_policy_flies_hex_maps_with_the_q_head_only(free_run, tmp_path, capsys):
    capsys.readouterr()
    hex_maps = ["--eval-seeds", "3000000:3000003", "--episodes", "3", "--set", "grid=hex"]
    assert main(["evaluate", "--model", str(free_run), *hex_maps, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"]["episodes"] == 3
    out = tmp_path / "linear"
    argv = ["train", "--scenario", "random-areas", *SMALL, "--timesteps", "800", "--seed", "2"]
    assert main(argv + ["--out", str(out), *QUICK, "--hp", "planner_head=linear"]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--model", str(out), *hex_maps]) == 2
    assert "linear action head" in capsys.readouterr().err


def test_evaluate__vin_rounds_is_train_fixed_point_or_a_count(capsys):
    for bad in ("0", "lots", "-3"):
        with pytest.raises(SystemExit):
            build_parser().parse_args(["evaluate", "--model", "m", "--vin-rounds", bad])
    args = build_parser().parse_args(["evaluate", "--model", "m", "--vin-rounds", "250"])
    assert args.vin_rounds == 250
    args = build_parser().parse_args(["evaluate", "--model", "m", "--map-set", "size-120"])
    assert args.map_set == "size-120"
