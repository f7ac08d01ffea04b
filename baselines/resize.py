"""A trained stable-baselines3 policy on maps of another size: the network rebuilt, its weights kept.

The map-wide networks read the whole ``grid`` image, so a policy trained on 30x30 maps was built
for a ``(C, 30, 30)`` observation space. Which of them can fly other sizes depends on what their
weights are:

``planner-vin`` (:class:`~baselines.networks.planner_vin.PlannerVIN`,
    :class:`~baselines.networks.heading_vin.HeadingPlannerVIN`) a 1x1-convolution cost network
    and a value iteration whose only size-dependent parts are buffers (the image's neighbour
    table), rebuilt for the new size: the weights carry over exactly. The value iteration's
    rounds ``K`` are the one choice: ``rounds=None`` takes the network's default for the new
    map (``2 (rows + cols)``), ``"train"`` keeps the trained ``K``, ``"fixed-point"`` gives
    ``K = rows * cols`` (no optimal route has more moves, so the values are the fixed point;
    the compiled search finds it in one pass whatever K is), an int sets K.
``team-planner-vin``  as planner-vin; its origin is the new map's (``extractor_kwargs``).
``vin`` (StandardVIN) convolutions only: carries over (its K as above).
``cnn``  ends in a linear layer over the flattened image: refused (its weights are of one size).
``mlp`` on the ``local`` observation  the same size on every map: nothing to rebuild.

:func:`resize_policy` replaces ``model.policy`` (and ``model.observation_space``) in place and
returns the model; :func:`value_rounds_of` reads the K a model uses.
"""

from __future__ import annotations

from typing import Any

from gymnasium import spaces

from uavthreat_env.validation import MAX_STEPS

__all__ = ["ROUNDS_CHOICES", "resize_policy", "value_rounds_of", "check_rounds"]

#: The named choices of ``rounds`` (besides None and an int >= 1).
ROUNDS_CHOICES = ("train", "fixed-point")


def check_rounds(rounds: object) -> int | str | None:
    """``rounds`` validated: None, ``"train"``, ``"fixed-point"`` or an int >= 1."""
    if rounds is None or rounds in ROUNDS_CHOICES:
        return rounds  # type: ignore[return-value]
    if isinstance(rounds, int) and not isinstance(rounds, bool) and 1 <= rounds <= MAX_STEPS:
        return rounds  # the kernels count rounds in machine integers
    raise ValueError(
        f"rounds={rounds!r}: give None (the network's default for the map), 'train' (the "
        "trained K), 'fixed-point' (K = rows * cols) or an int K in [1, 2**31 - 1]."
    )


def value_rounds_of(model: Any) -> int | None:
    """The value-iteration rounds K of a model's network (None: it has none)."""
    fx = getattr(getattr(model, "policy", None), "features_extractor", None)
    return getattr(fx, "n_rounds", None)


def resize_policy(
    model: Any,
    observation_space: spaces.Box,
    rounds: int | str | None = None,
    extractor_kwargs: dict[str, Any] | None = None,
) -> Any:
    """``model`` with its policy rebuilt for ``observation_space`` (module doc), weights kept.

    ``rounds`` sets the value-iteration rounds of a VIN network (module doc); ``extractor_kwargs``
    override further keywords of its features extractor (e.g. a team network's ``origin``).
    A policy whose weights depend on the image size (``cnn``) raises ``ValueError``. A model
    whose space already matches and needs no other change is returned as it is.
    """
    rounds = check_rounds(rounds)
    policy = model.policy
    old = policy.observation_space
    kwargs = dict(getattr(model, "policy_kwargs", {}) or {})
    fx_kwargs = dict(kwargs.get("features_extractor_kwargs", {}) or {})
    fx = getattr(policy, "features_extractor", None)
    # HeadingPlannerVIN always runs to its fixed point: it has no K to choose
    has_rounds = "n_rounds" in _init_keywords(kwargs)
    changes = dict(extractor_kwargs or {})
    if has_rounds and rounds is not None:
        rows, cols = (int(x) for x in observation_space.shape[-2:])
        k = {"train": getattr(fx, "n_rounds", None), "fixed-point": rows * cols}.get(
            rounds,  # type: ignore[arg-type]
            rounds,
        )
        changes["n_rounds"] = int(k)  # type: ignore[arg-type]
    same_space = getattr(old, "shape", None) == observation_space.shape
    if same_space and not changes:
        return model
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 3:
        raise ValueError(
            f"observation_space={observation_space!r}: only image observations (grid, "
            "egocentric) change with the map's size; a 'local' policy needs no rebuilding."
        )
    if old.shape[0] != observation_space.shape[0]:
        raise ValueError(
            f"the model reads {old.shape[0]} observation channels, the maps give "
            f"{observation_space.shape[0]}: evaluate with the kinematics (heading planes) and "
            "observation it was trained with."
        )
    fx_kwargs.update(changes)
    kwargs["features_extractor_kwargs"] = fx_kwargs
    new = type(policy)(observation_space, policy.action_space, _constant_schedule, **kwargs)
    try:
        new.load_state_dict(policy.state_dict())
    except RuntimeError as exc:
        raise ValueError(
            f"the policy {type(fx).__name__} has weights of one image size ({old.shape}) and "
            f"cannot fly {observation_space.shape} maps ({str(exc).splitlines()[0]}): the "
            "map-wide policies planner-vin, team-planner-vin and vin can."
        ) from None
    new.set_training_mode(False)
    model.policy = new
    model.observation_space = observation_space
    return model


def _init_keywords(policy_kwargs: dict[str, Any]) -> set[str]:
    """The keywords the features extractor class of ``policy_kwargs`` takes."""
    import inspect

    cls = policy_kwargs.get("features_extractor_class")
    if cls is None:
        return set()
    return set(inspect.signature(cls.__init__).parameters)


def _constant_schedule(_: float) -> float:
    """The learning-rate schedule of a policy that is only flown (its optimizer is never used)."""
    return 0.0
