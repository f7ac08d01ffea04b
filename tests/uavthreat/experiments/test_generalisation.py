"""Tests of uavthreat.experiments.generalisation: the held-out map sets unlike the training maps
(disjoint, checksummed) and the evaluation config a set makes of a run's."""

from __future__ import annotations

import dataclasses

import pytest

from baselines.training.train_config import DEFAULT_EVAL_SEEDS, DEFAULT_TRAIN_SEEDS, TrainConfig
from uavthreat.experiments.generalisation import (
    MAP_SETS,
    MapSetChecksumError,
    check_held_out,
    eval_config,
    get_map_set,
    map_set_checksum,
    map_set_maps,
    model_for_maps,
    verify_map_set,
)
from uavthreat.rlbench.suites import SUITES, scenario_digest


def _overlap(a, b) -> bool:
    return a[0] < b[1] and b[0] < a[1]


def test_map_sets__are_disjoint_from_every_training_and_held_out_range():
    ranges = [DEFAULT_TRAIN_SEEDS, DEFAULT_EVAL_SEEDS]
    for suite in SUITES.values():
        for task in suite.tasks:
            ranges += [r for r in (task.train_seeds, task.val_seeds, task.test_seeds) if r]
    for ms in MAP_SETS.values():
        assert ms.n_maps >= 100
        for r in ranges:
            assert not _overlap(ms.seeds, r), (ms.name, r)
        check_held_out(
            ms,
            TrainConfig(
                scenario="random-areas",
                train_seeds=DEFAULT_TRAIN_SEEDS,
                eval_seeds=DEFAULT_EVAL_SEEDS,
            ),
        )


@pytest.mark.parametrize("name", sorted(MAP_SETS))
def test_map_sets__generate_the_maps_they_froze(name):
    verify_map_set(MAP_SETS[name])


def test_map_sets__differ_from_the_training_distribution_only_on_their_axis():
    base = map_set_maps(get_map_set("in-distribution"))[0][1]
    assert (base.grid.rows, base.grid.cols, base.grid.kind) == (30, 30, "square")
    assert map_set_maps(get_map_set("size-120"))[0][1].grid.rows == 120
    assert map_set_maps(get_map_set("hex"))[0][1].grid.kind == "hex"
    walls = map_set_maps(get_map_set("walls"))[0][1]
    assert (walls.risk.p_kill >= 1.0).any() and not (base.risk.p_kill >= 1.0).any()
    # no two sets share a map
    digests = {}
    for ms in MAP_SETS.values():
        seed, sc = map_set_maps(dataclasses.replace(ms, seeds=(ms.seeds[0], ms.seeds[0] + 3)))[0]
        assert digests.setdefault(scenario_digest(sc), ms.name) == ms.name


def test_map_sets__a_changed_generator_is_refused_by_name():
    ms = get_map_set("in-distribution")
    changed = dataclasses.replace(ms, scenario_kwargs={"p_max": 0.8})
    assert map_set_checksum(changed) != ms.checksum
    with pytest.raises(MapSetChecksumError, match="in-distribution"):
        verify_map_set(dataclasses.replace(changed, seeds=ms.seeds))
    with pytest.raises(ValueError, match="unknown"):
        get_map_set("size-1000")


def test_check_held_out__refuses_a_set_inside_the_training_seeds():
    ms = get_map_set("in-distribution")
    config = TrainConfig(
        scenario="random-areas", train_seeds=(0, 4_000_000), eval_seeds=(5_000_000, 5_000_010)
    )
    with pytest.raises(ValueError, match="overlaps the run's train_seeds"):
        check_held_out(ms, config)


def test_eval_config__overrides_the_generator_and_the_sim_but_not_the_kinematics():
    config = TrainConfig(
        scenario="random-areas",
        policy="planner-vin",
        observation="grid",
        algo="dagger",
        train_seeds=DEFAULT_TRAIN_SEEDS,
        eval_seeds=DEFAULT_EVAL_SEEDS,
    )
    cfg = eval_config(config, {"rows": 60, "cols": 60}, {"threat_speed": 0.1, "max_cycles": 50})
    assert cfg.scenario_kwargs == {"rows": 60, "cols": 60}
    assert (cfg.sim.threat_speed, cfg.sim.max_cycles) == (0.1, 50)
    assert config.scenario_kwargs == {} and config.sim.threat_speed != 0.1  # not changed
    with pytest.raises(ValueError, match="kinematics"):
        eval_config(config, {}, {"kinematics": "turn-limited"})
    with pytest.raises(ValueError, match="observation"):
        eval_config(config, {}, {"observation": "local"})
    with pytest.raises(ValueError, match="seed"):
        eval_config(config, {"seed": 3}, None)
    with pytest.raises(ValueError, match="threat_speed"):
        eval_config(config, {}, {"threat_speed": -1.0})
    with pytest.raises(TypeError, match="unexpected keyword"):
        eval_config(config, {}, {"no_such_option": 1})


def test_model_for_maps__leaves_the_trained_model_for_the_next_set():
    """A run of sets (the rounds experiment: K train, K map, fixed point, then a larger map):
    each set starts from the trained network, not from the last set's K."""
    from types import SimpleNamespace

    from gymnasium import spaces

    from baselines.networks.planner_vin import PlannerPolicy, planner_policy_kwargs
    from baselines.resize import value_rounds_of
    from uavthreat_env.observations import observation_box
    from uavthreat_env.scenarios import random_areas

    small, big = random_areas(8, 9, k=2, seed=0), random_areas(16, 16, k=2, seed=0)
    box = observation_box("grid", small.grid)
    kwargs = planner_policy_kwargs()
    policy = PlannerPolicy(box, spaces.Discrete(8), lambda _: 1e-3, **kwargs)
    model = SimpleNamespace(policy=policy, policy_kwargs=kwargs, observation_space=box)
    config = SimpleNamespace(
        sim=SimpleNamespace(kinematics="free", observation="grid", local_size=5)
    )
    assert value_rounds_of(model_for_maps(model, config, small, "fixed-point")) == 8 * 9
    assert value_rounds_of(model_for_maps(model, config, small, None)) == 2 * (8 + 9)
    assert value_rounds_of(model_for_maps(model, config, big, "train")) == 2 * (8 + 9)
    assert value_rounds_of(model_for_maps(model, config, big, None)) == 2 * (16 + 16)
    assert model.policy is policy and model.observation_space is box
