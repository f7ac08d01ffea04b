"""Bad hyperparameters and seeds of a training run: refused when the config is built.

Every documented hyperparameter of every algorithm (:func:`default_hyperparameters`,
:data:`IMITATION_DEFAULTS`) has a row in :data:`HP_RANGES`; a value outside it is a
:class:`SettingError` naming ``hyperparameters[KEY]`` and the value, raised by
:class:`TrainConfig` before stable-baselines3, torch or the imitation learner sees it, and
:func:`train` writes nothing to ``out`` until the model is built.
"""

from __future__ import annotations

import pytest

from baselines.training.hyperparameters import HP_RANGES, SettingError, check_setting
from baselines.training.ppo_config import PPOConfig
from baselines.training.train_config import (
    ALGOS,
    IMITATION_DEFAULTS,
    TrainConfig,
    default_hyperparameters,
)


@pytest.mark.parametrize("algo", ALGOS)
def test_bad_inputs__every_documented_hyperparameter_has_a_range_its_default_is_in(algo):
    for key, value in default_hyperparameters(algo).items():
        if key == "planner_head":  # a choice, not a number
            continue
        assert key in HP_RANGES, key
        check_setting(key, value, HP_RANGES[key])
    TrainConfig(algo=algo, scenario="tiny", hyperparameters=default_hyperparameters(algo))


@pytest.mark.parametrize(
    "algo, key, value",
    [
        ("ppo", "n_steps", 0),
        ("maskable-ppo", "n_steps", 0),
        ("ppo", "n_steps", 2.5),
        ("ppo", "batch_size", 0),
        ("ppo", "batch_size", 1),  # SB3's PPO normalises advantages per minibatch
        ("bc+ppo", "batch_size", 1),  # the imitation algorithms' model is a PPO too
        ("ppo", "n_epochs", 0),
        ("ppo", "learning_rate", -1),
        ("ppo", "learning_rate", 0),
        ("ppo", "gamma", 0),
        ("ppo", "gamma", 1.5),
        ("ppo", "gae_lambda", -0.1),
        ("ppo", "clip_range", -0.2),
        ("ppo", "ent_coef", float("nan")),
        ("ppo", "vf_coef", -1),
        ("ppo", "max_grad_norm", -1),
        ("ppo", "features_dim", 0),
        ("ppo", "learning_rate", True),
        ("ppo", "learning_rate", "fast"),
        ("dqn", "batch_size", 0),
        ("dqn", "buffer_size", 0),
        ("dqn", "learning_starts", -1),
        ("dqn", "train_freq", 0),
        ("dqn", "gradient_steps", 0),
        ("dqn", "gradient_steps", -2),
        ("dqn", "target_update_interval", 0),
        ("dqn", "exploration_fraction", 1.5),
        ("dqn", "exploration_final_eps", -0.1),
        ("dqn", "learning_rate", -1),
        ("dqn", "gamma", 2),
        ("dagger", "maps_per_round", 0),
        ("dagger", "rounds", 0),
        ("bc", "episodes_first", 0),
        ("dagger", "episodes_later", 0),
        ("bc", "expert_noise", 1.5),
        ("bc", "bc_epochs", 0),
        ("bc", "bc_learning_rate", 0),
        ("bc", "bc_batch_size", 0),
        ("dagger", "expert_c", -1),
        ("dagger", "expert_penalty", -1),
        ("bc+ppo", "imitation_fraction", 1.5),
    ],
)
def test_bad_inputs__hyperparameter_out_of_range_is_refused_by_name(algo, key, value):
    with pytest.raises(SettingError, match=rf"^hyperparameters\['{key}'\]=") as info:
        TrainConfig(algo=algo, scenario="tiny", hyperparameters={key: value})
    assert info.value.key == key and repr(value) in str(info.value)
    assert "give " in str(info.value)  # says what to do
    # a command line names it by its flag
    assert info.value.named(f"--hp {key}").startswith(f"--hp {key}={value!r} ")


def test_bad_inputs__sb3s_gradient_steps_minus_one_is_taken():
    """SB3's documented ``gradient_steps=-1`` (one gradient step per env step of the rollout)
    is a setting, not an out-of-range count."""
    cfg = TrainConfig(algo="dqn", scenario="tiny", hyperparameters={"gradient_steps": -1})
    assert cfg.hyperparameters["gradient_steps"] == -1
    assert "an int in [1, " in HP_RANGES["gradient_steps"].words()
    assert HP_RANGES["gradient_steps"].words().endswith(" or -1")


def test_bad_inputs__a_rollout_of_one_transition_is_refused():
    # SB3 asserts n_steps * n_envs > 1 (advantages normalised over the rollout)
    with pytest.raises(SettingError, match=r"hyperparameters\['n_steps'\]=1 with 1 sub-env"):
        TrainConfig(algo="ppo", scenario="tiny", n_episodes=1, hyperparameters={"n_steps": 1})
    TrainConfig(algo="ppo", scenario="tiny", n_episodes=2, hyperparameters={"n_steps": 1})
    TrainConfig(algo="dqn", scenario="tiny", n_episodes=1)  # DQN has no rollouts


def test_bad_inputs__dqn_refuses_a_value_loss_weight():
    with pytest.raises(ValueError, match=r"\['vf_coef'\] are not known for dqn"):
        TrainConfig(algo="dqn", scenario="tiny", hyperparameters={"vf_coef": 0.5})


@pytest.mark.parametrize("seed", [-1, 2**32, 2**64, True, 1.5])
def test_bad_inputs__seed_outside_32_bits_is_refused_by_name(seed):
    with pytest.raises(SettingError, match=rf"^seed={seed!r} ") as info:
        TrainConfig(algo="ppo", scenario="tiny", seed=seed)
    assert info.value.key is None and "[0, 4294967295]" in str(info.value)
    assert TrainConfig(algo="ppo", scenario="tiny", seed=2**32 - 1).seed == 2**32 - 1


@pytest.mark.parametrize(
    "field, value", [("n_steps", 0), ("batch_size", 0), ("learning_rate", 0.0), ("gamma", 0.0)]
)
def test_bad_inputs__batched_ppo_checks_the_same_table(field, value):
    with pytest.raises(SettingError, match=rf"^{field}={value!r} is out of range") as info:
        PPOConfig(**{field: value})
    assert info.value.key == field


def test_bad_inputs__imitation_keys_are_the_documented_ones():
    assert set(IMITATION_DEFAULTS) - {"planner_head"} <= set(HP_RANGES)


def test_bad_inputs__a_model_that_cannot_be_built_writes_nothing(tmp_path):
    pytest.importorskip("stable_baselines3")
    from baselines.training.trainer import train

    config = TrainConfig(algo="ppo", scenario="tiny", timesteps=64, init_from=str(tmp_path / "no"))
    out = tmp_path / "run"
    with pytest.raises(ValueError, match="init_from"):
        train(config, out)
    assert not out.exists()  # no config.json, no checkpoints/ of a run that never trained


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"checkpoint_every": 0}, r"checkpoint_every=0 is out of range"),  # read as eval_every
        ({"checkpoint_every": -1}, r"checkpoint_every=-1"),
        ({"checkpoint_every": True}, r"checkpoint_every=True is not an integer"),
        ({"init_from": 3}, r"init_from=3 is not a file path"),
        ({"hyperparameters": None}, r"hyperparameters=None is not a dict"),
        ({"hyperparameters": [1]}, r"hyperparameters=\[1\] is not a dict"),
        ({"hyperparameters": {"net_arch": "x"}}, r"hyperparameters\['net_arch'\]='x'"),
        ({"hyperparameters": {"net_arch": {"pi": [64], "vf": [0]}}}, r"net_arch'\]=\{'pi'"),
        ({"hyperparameters": {"net_arch": {"actor": [64]}}}, r"net_arch'\]=\{'actor'"),
    ],
)
def test_bad_inputs__run_fields_beside_the_hyperparameters(fields, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig(scenario="tiny", **fields)


def test_bad_inputs__net_arch_of_both_forms_is_accepted():
    for arch in ([32, 32], {"pi": [64], "vf": [32]}):
        assert (
            TrainConfig(scenario="tiny", hyperparameters={"net_arch": arch}).hp["net_arch"] == arch
        )
