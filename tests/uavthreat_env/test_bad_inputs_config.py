"""Property-based bad-input suite of the configuration: every field of ``SimConfig``, each term
of ``reward_weights``, ``SimConfig.build`` (keywords over a config), ``replace`` and
``from_dict`` get wrong types, NaN and infinities, out-of-range and huge values and wrong shapes
(``bad_inputs_cases.BAD``), one at a time. Each call returns a valid config or raises a
``ValueError`` naming the argument."""

from __future__ import annotations

import dataclasses
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env.config import MAX_REWARD_WEIGHT, REWARD_TERMS, SimConfig

from .bad_inputs_cases import BAD, outcome

FIELDS = sorted(f.name for f in dataclasses.fields(SimConfig))
FAST = settings(max_examples=examples(300), deadline=None)


def valid(cfg) -> None:
    """An accepted config: every field of its type, the weights finite and in range, and it
    hashes and round-trips through JSON."""
    assert isinstance(cfg, SimConfig)
    assert set(cfg.reward_weights) == set(REWARD_TERMS)
    for w in cfg.reward_weights.values():
        assert isinstance(w, float) and math.isfinite(w) and 0.0 <= w <= MAX_REWARD_WEIGHT
    names = ("n_uavs", "max_cycles", "initial_heading", "report_every", "launch_interval")
    for name in (*names, "sensor_radius"):
        v = getattr(cfg, name)
        assert v is None or (type(v) is int and v >= 0), (name, v)
    if cfg.sensor_radius:  # a sensor's readings carry information
        assert 0.0 <= cfg.sensor_p_false_alarm < cfg.sensor_p_detect <= 1.0
    assert type(cfg.k) is int and type(cfg.local_size) is int and cfg.local_size % 2 == 1
    assert isinstance(cfg.gamma, float) and 0.0 < cfg.gamma <= 1.0
    hash(cfg)
    assert SimConfig.from_dict(cfg.to_dict()) == cfg


@FAST
@given(field=st.sampled_from(FIELDS), bad=BAD)
def test_bad_inputs__sim_config_fields(field, bad):
    category, value = bad
    outcome("SimConfig()", category, lambda: SimConfig(**{field: value}), field, valid)


@FAST
@given(field=st.sampled_from(FIELDS), bad=BAD, how=st.sampled_from(["build", "replace"]))
def test_bad_inputs__sim_config_build_and_replace(field, bad, how):
    category, value = bad
    base = SimConfig(observation="local", reward_weights={"step_cost": 0.1})
    if how == "build":
        fn = lambda: SimConfig.build(base, **{field: value})  # noqa: E731
    else:
        fn = lambda: base.replace(**{field: value})  # noqa: E731
    outcome(f"SimConfig.{how}", category, fn, field, valid)


@FAST
@given(term=st.sampled_from([*REWARD_TERMS, "bogus"]), bad=BAD, merge=st.booleans())
def test_bad_inputs__reward_weights(term, bad, merge):
    category, value = bad
    weights = {term: value}
    if merge:  # term by term over a config's weights
        fn = lambda: SimConfig.build(SimConfig(), reward_weights=weights)  # noqa: E731
    else:
        fn = lambda: SimConfig(reward_weights=weights)  # noqa: E731
    outcome("reward_weights", category, fn, ["reward_weights", repr(term)], valid)


@FAST
@given(bad=BAD)
def test_bad_inputs__reward_weights_not_a_mapping(bad):
    category, value = bad
    outcome(
        "reward_weights=",
        category,
        lambda: SimConfig(reward_weights=value),
        "reward_weights",
        valid,
    )


@FAST
@given(bad=BAD)
def test_bad_inputs__build_config_argument(bad):
    category, value = bad
    outcome("SimConfig.build(config)", category, lambda: SimConfig.build(value), "config", valid)


@FAST
@given(field=st.sampled_from([*FIELDS, "format", "version", None]), bad=BAD)
def test_bad_inputs__from_dict(field, bad):
    category, value = bad
    if field is None:  # the whole document; an unknown key is named as Python names keywords
        fn, names = (lambda: SimConfig.from_dict(value)), ["data", "unexpected keyword argument"]
    else:
        data = {**SimConfig().to_dict(), field: value}
        fn, names = (lambda: SimConfig.from_dict(data)), [field, "data"]
    outcome("SimConfig.from_dict", category, fn, names, valid)


def test_bad_inputs__from_dict_format_that_is_an_array():
    """``format != FORMAT`` with an array raised numpy's truth-value error."""
    import numpy as np
    import pytest

    with pytest.raises(ValueError, match="format"):
        SimConfig.from_dict({"format": np.zeros((2, 2))})


def test_bad_inputs__simconfig_names_an_unknown_keyword_and_the_options():
    """As parallel_env(foo=1) does: a ValueError (UnknownOptionError) listing the fields."""
    import pytest

    from uavthreat_env.config import UnknownOptionError

    with pytest.raises(UnknownOptionError, match=r"unexpected keyword argument 'foo'.*'n_uavs'"):
        SimConfig(foo=1)
    assert isinstance(UnknownOptionError("x"), ValueError)
    assert SimConfig(n_uavs=2).replace(k=2).k == 2  # replace goes through the same __init__
