"""A trained model against the reference and the random policy, on the model's own mission.

:func:`evaluate_model` reloads a model written by ``uavthreat train`` (and its
``config.json``), rebuilds the mission (the training scenario, its held-out maps, or a given
scenario) and plays the model, the Bellman-Ford reference and uniformly random legal moves
through :func:`uavthreat_env.evaluation.evaluate_policy` on the same episode seeds;
:func:`report_summary` is the JSON entry of one policy. The command is
:mod:`uavthreat.cli.evaluate`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path as FilePath
from typing import Any

from uavthreat.experiments.scenario_params import check_scenario_params, short_repr
from uavthreat_env.evaluation import MissionReport
from uavthreat_env.validation import is_int

__all__ = ["MISSION_KEYS", "check_model_config", "report_summary", "evaluate_model"]

#: Keys of a training run's ``config.json`` that define the mission and the model (``n_uavs``
#: and ``observation`` sit under ``"sim"`` in version 2); a config without one of them is
#: refused rather than evaluated on a default mission.
MISSION_KEYS = ("algo", "scenario", "scenario_kwargs", "n_uavs", "observation")
#: The files ``uavthreat train`` writes into a run directory.
MODEL_FILE = "model.zip"
CONFIG_FILE = "config.json"


def check_model_config(model_path: str | os.PathLike) -> dict[str, Any]:
    """Read the ``config.json`` next to ``model_path`` and check it names the whole mission.

    Raises ``ValueError`` naming the file for a config that is missing, not UTF-8, not JSON,
    not a mapping, or lacks one of :data:`MISSION_KEYS` (the loader would otherwise fill it
    with a default, e.g. evaluate on ``paper`` a model trained elsewhere). Returns the mapping.
    """
    path = FilePath(model_path)
    if path.is_dir():
        path = path / MODEL_FILE
    cfg = path.parent / CONFIG_FILE
    if not path.is_file() or not cfg.is_file():
        return {}  # the loader names the missing file
    try:
        data = json.loads(cfg.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{os.fspath(cfg)!r} is not UTF-8 text ({exc.reason} at byte {exc.start})."
        ) from None
    except RecursionError:
        raise ValueError(
            f"{os.fspath(cfg)!r} is nested too deeply to be a training config."
        ) from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{os.fspath(cfg)!r} is not valid JSON: {exc}.") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"{os.fspath(cfg)!r} holds a {type(data).__name__}, not the mapping that "
            "'uavthreat train' writes."
        )
    if isinstance(data.get("sim"), dict):
        # version 2 nests the simulation options (team size, observation, ...) under "sim"
        data = {**data, **{k: v for k, v in data["sim"].items() if k in MISSION_KEYS}}
    missing = [k for k in MISSION_KEYS if k not in data]
    if missing:
        raise ValueError(
            f"{os.fspath(cfg)!r} has no key(s) {missing}: it does not say which mission the "
            "model was trained on; give the config.json that 'uavthreat train' wrote."
        )
    kinds = {"algo": str, "scenario": str, "scenario_kwargs": dict, "observation": str}
    for key, kind in kinds.items():
        if not isinstance(data[key], kind):
            raise ValueError(
                f"{os.fspath(cfg)!r} has {key}={short_repr(data[key])}: give a {kind.__name__}."
            )
    if not is_int(data["n_uavs"]) or data["n_uavs"] < 1:
        raise ValueError(
            f"{os.fspath(cfg)!r} has n_uavs={short_repr(data['n_uavs'])}: give an int >= 1."
        )
    check_scenario_params(
        data["scenario"], data["scenario_kwargs"], prefix=f"{os.fspath(cfg)!r} scenario_kwargs."
    )
    return data


def report_summary(report: MissionReport) -> dict[str, Any]:
    """The JSON entry of one policy: ``p_at_least_1``, ``p_all``, ``mean_steps``, ``episodes``."""
    m = report.n_uavs
    return {
        "p_at_least_1": report.p_at_least(1),
        "p_all": report.p_all,
        "mean_steps": float(report.mean_flight_time),
        "episodes": int(report.episodes),
        "p_at_least_1_ci": list(report.interval(1)),
        "p_all_ci": list(report.interval(m)),
        "n_uavs": m,
    }


def evaluate_model(
    model_path: str,
    episodes: int = 100,
    seed: int = 0,
    scenario: Any = None,
    deterministic: bool = True,
    eval_seeds: tuple[int, int] | None = None,
    *,
    scenario_params: dict[str, Any] | None = None,
    sim_options: dict[str, Any] | None = None,
    map_set: str | None = None,
    rounds: int | str | None = None,
) -> dict[str, MissionReport]:
    """Reports of the model, the reference and the random policy on the model's mission.

    ``eval_seeds`` (lo, hi) evaluates on those random maps of the training scenario instead
    (``episodes`` spread over them), with its generator parameters updated by
    ``scenario_params`` (e.g. ``{"rows": 120, "cols": 120}``: maps unlike the training maps);
    a range overlapping the run's ``train_seeds`` (or the seed of its one training map) is
    refused: those maps are not held out. ``map_set`` names a held-out set of
    :data:`uavthreat.experiments.generalisation.MAP_SETS` instead (one episode per map).
    ``sim_options`` override fields of the run's evaluation
    :class:`~uavthreat_env.config.SimConfig` (validated as it validates them; the kinematics and
    the observation stay the model's). A map-wide network meets maps of another size rebuilt
    for them (:func:`baselines.resize.resize_policy`, ``rounds`` its value-iteration rounds K:
    None the network's default for the map, ``"train"``, ``"fixed-point"`` or an int).
    """
    check_model_config(model_path)
    from baselines.agent_evaluation import evaluate_agent, range_maps
    from baselines.agents import RandomPolicy, agent_policy, load_agent, reference_policy
    from uavthreat.experiments.generalisation import (
        check_held_out,
        eval_config,
        get_map_set,
        model_for_maps,
    )
    from uavthreat_env.sim import resolve_scenario

    model, config = load_agent(model_path)
    params = dict(scenario_params or {})
    maps = None
    if map_set is not None:
        if scenario is not None or eval_seeds is not None or params:
            raise ValueError(
                "--map-set with --scenario, --eval-seeds or --set: a map set is its own maps; "
                "give one of them."
            )
        ms = get_map_set(map_set)
        check_held_out(ms, config)
        params = dict(ms.scenario_kwargs)
        episodes = ms.n_maps
        maps = [(s, 1) for s in range(*ms.seeds)]
    elif eval_seeds is not None:
        if scenario is not None:
            raise ValueError("--eval-seeds and --scenario: give one (held-out maps or a mission).")
        lo, hi = eval_seeds
        tr = config.train_seeds
        fixed = config.scenario_kwargs.get("seed")
        if tr is not None and lo < tr[1] and tr[0] < hi:
            raise ValueError(
                f"--eval-seeds {lo}:{hi} overlaps the run's train_seeds {tr[0]}:{tr[1]}: those "
                "maps were trained on; give a disjoint range."
            )
        if tr is None and is_int(fixed) and lo <= fixed < hi:
            raise ValueError(
                f"--eval-seeds {lo}:{hi} contains the run's training map seed={fixed}: give a "
                "range without it."
            )
        maps = range_maps(eval_seeds, episodes)
    elif params:
        raise ValueError(
            "scenario_params (--set) without --eval-seeds: they change the generator of the "
            "held-out maps; give --eval-seeds LO:HI (or --scenario NAME --set ...)."
        )
    config = eval_config(config, params, sim_options)
    if scenario is not None:
        first = scenario
    else:
        kwargs = dict(config.scenario_kwargs)
        map_seed = maps[0][0] if maps else (config.eval_seeds or (None,))[0]
        if map_seed is not None:
            kwargs["seed"] = map_seed
        first = resolve_scenario(config.scenario, **kwargs)
    model = model_for_maps(model, config, first, rounds)

    def ev(policy: Any, **kw: Any) -> MissionReport:
        return evaluate_agent(policy, config, episodes, seed, scenario=scenario, maps=maps, **kw)

    return {
        "model": ev(agent_policy(model, config, deterministic=deterministic, seed=seed)),
        "reference": ev(reference_policy(), observation="grid"),
        "random": ev(RandomPolicy(seed)),
    }
