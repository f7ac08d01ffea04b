"""The sweep config: parsing and validation of its file (``uavthreat sweep``; paper §7, §9).

A config is YAML (read with PyYAML from the ``ray`` extra) or JSON; its keys
(:data:`CONFIG_KEYS`) and an example are documented once, in :mod:`uavthreat.cli.sweep`
(``uavthreat sweep --help``).

Every error is a :class:`SweepConfigError` (a ``ValueError``) naming the file or the key and
the bad value: a file that is not UTF-8, not valid JSON/YAML or nested too deeply, a key of
the wrong type, scenario params the factory does not take, or a grid without any cell (every
k larger than every n_uavs).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from planners.team.strategies import STRATEGIES
from planners.weights import MAX_C
from uavthreat.experiments.scenario_params import check_scenario_params, short_repr
from uavthreat.experiments.strategy_eval import DEFAULT_C
from uavthreat_env.evaluation import DEFAULT_CHUNK
from uavthreat_env.risk import RISK_MODELS
from uavthreat_env.scenarios import scenario_names
from uavthreat_env.validation import check_real, is_int

__all__ = [
    "DEFAULT_C",
    "CONFIG_KEYS",
    "ScenarioSpec",
    "SweepConfig",
    "SweepConfigError",
    "load_config",
    "parse_config",
]

#: Deepest nesting of a ``params`` value (a scenario parameter is a number, word or short list).
MAX_PARAM_DEPTH = 8

#: The keys a config may have.
CONFIG_KEYS = (
    "scenarios",
    "strategies",
    "n_uavs",
    "k",
    "models",
    "episodes",
    "c",
    "seed",
    "chunk_size",
    "retries",
)


class SweepConfigError(ValueError):
    """A bad sweep config: the message names the key, the bad value and what to give instead."""


@dataclass(frozen=True)
class ScenarioSpec:
    """One entry of ``scenarios``: a registered name (or ``.npz`` file), its seeds and params."""

    name: str
    seeds: tuple[int | None, ...] = (None,)  # None: the factory's default (or a file)
    params: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class SweepConfig:
    """A parsed sweep config (see the module docstring for the file format)."""

    scenarios: tuple[ScenarioSpec, ...]
    strategies: tuple[str, ...]
    n_uavs: tuple[int, ...]
    k: tuple[int, ...]
    models: tuple[str, ...] = ("latent",)
    episodes: tuple[int, ...] = (10000,)
    c: float = DEFAULT_C
    seed: int = 0
    chunk_size: int = DEFAULT_CHUNK  # Monte Carlo episodes per batch (evaluation's default)
    retries: int = 2


def _as_list(key: str, value: Any) -> list:
    if isinstance(value, (list, tuple)):
        if not value:
            raise SweepConfigError(f"config key {key!r} is an empty list: give at least one value.")
        return list(value)
    return [value]


def _ints(key: str, value: Any, low: int) -> tuple[int, ...]:
    out = []
    for v in _as_list(key, value):
        if not is_int(v) or not low <= v < 2**63:  # numpy int64 downstream
            raise SweepConfigError(
                f"config key {key!r} has {short_repr(v)}: give an int >= {low} (and below "
                "2**63) or a list of them."
            )
        out.append(int(v))
    return tuple(dict.fromkeys(out))  # keep the order, drop repeats


def _scenario_spec(k: int, entry: Any) -> ScenarioSpec:
    if isinstance(entry, str):
        entry = {"name": entry}
    if not isinstance(entry, Mapping):
        raise SweepConfigError(
            f"scenarios[{k}]={short_repr(entry)} is not a name or a mapping: give e.g. 'paper' or "
            "{name: random-areas, seeds: [0, 1], params: {rows: 30}}."
        )
    unknown = sorted(repr(x) for x in set(entry) - {"name", "seeds", "params"})
    if unknown:
        raise SweepConfigError(
            f"scenarios[{k}] has unknown key(s) {short_repr(unknown)}: use name, seeds and params."
        )
    name = entry.get("name")
    if not isinstance(name, str) or not (name.endswith(".npz") or name in scenario_names()):
        raise SweepConfigError(
            f"scenarios[{k}] has name={short_repr(name)}: give one of {scenario_names()} or a .npz file."
        )
    seeds_raw = entry.get("seeds")
    seeds: tuple[int | None, ...] = (
        (None,) if seeds_raw is None else _ints(f"scenarios[{k}].seeds", seeds_raw, 0)
    )
    params = entry.get("params") or {}
    if not isinstance(params, Mapping) or not all(isinstance(p, str) for p in params):
        raise SweepConfigError(
            f"scenarios[{k}].params={short_repr(params)} is not a mapping of parameter names "
            "to values."
        )
    for p, v in params.items():
        _check_json_value(f"scenarios[{k}].params.{p}", v, MAX_PARAM_DEPTH)
    for reserved in ("seed", "model", "n_uavs"):
        if reserved in params:
            raise SweepConfigError(
                f"scenarios[{k}].params has {reserved!r}: give it as "
                f"{'seeds' if reserved == 'seed' else reserved + 's' if reserved == 'model' else 'n_uavs'} "
                "of the sweep instead."
            )
    if name.endswith(".npz") and (seeds != (None,) or params):
        raise SweepConfigError(
            f"scenarios[{k}] is the file {name!r}: a file takes no seeds or params."
        )
    try:
        check_scenario_params(name, params, prefix=f"scenarios[{k}].params.")
    except ValueError as exc:
        raise SweepConfigError(str(exc)) from None
    return ScenarioSpec(name, seeds, tuple(sorted(params.items())))


def _check_json_value(key: str, value: Any, depth: int) -> None:
    # A cell's id is the JSON of its spec: params must be plain, finite JSON values.
    if value is None or isinstance(value, (bool, str)) or is_int(value):
        return
    if isinstance(value, float):
        if value != value or value in (float("inf"), float("-inf")):
            raise SweepConfigError(f"{key}={value!r} is not a finite number.")
        return
    if depth <= 0:
        raise SweepConfigError(
            f"{key} is nested too deeply: give a number, a word or a short list."
        )
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_json_value(f"{key}[{i}]", v, depth - 1)
        return
    if isinstance(value, Mapping):
        for k_, v in value.items():
            if not isinstance(k_, str):
                raise SweepConfigError(f"{key} has the key {short_repr(k_)}: keys are names.")
            _check_json_value(f"{key}.{k_}", v, depth - 1)
        return
    raise SweepConfigError(
        f"{key}={short_repr(value)} is a {type(value).__name__}: give a number, a word, "
        "true/false or a list."
    )


def parse_config(data: Any) -> SweepConfig:
    """Validate a config mapping (as read from YAML or JSON) into a :class:`SweepConfig`."""
    if not isinstance(data, Mapping):
        raise SweepConfigError(
            f"the config is {type(data).__name__}, not a mapping: give keys such as "
            "scenarios, strategies, n_uavs, k, episodes."
        )
    data = dict(data)
    if "model" in data and "models" not in data:
        data["models"] = data.pop("model")
    unknown = sorted(repr(x) for x in set(data) - set(CONFIG_KEYS))
    if unknown:
        raise SweepConfigError(
            f"config has unknown key(s) {short_repr(', '.join(unknown))}: use some of {CONFIG_KEYS}."
        )
    if "scenarios" not in data:
        raise SweepConfigError("config has no 'scenarios': give a list of scenario names.")
    scenarios = tuple(
        _scenario_spec(i, e) for i, e in enumerate(_as_list("scenarios", data["scenarios"]))
    )
    strategies = tuple(_as_list("strategies", data.get("strategies", list(STRATEGIES))))
    for s in strategies:
        if s not in STRATEGIES:
            raise SweepConfigError(
                f"config key 'strategies' has {short_repr(s)}: use some of {list(STRATEGIES)}."
            )
    models = tuple(_as_list("models", data.get("models", ["latent"])))
    for m in models:
        if m not in RISK_MODELS:
            raise SweepConfigError(
                f"config key 'models' has {short_repr(m)}: use some of {list(RISK_MODELS)}."
            )
    c = data.get("c", DEFAULT_C)
    c = check_real(
        "config key 'c'",
        c,
        lo=0.0,
        hi=MAX_C,
        hint=f"give a number in [0, {MAX_C:g}] (Eq. 7; MAX_C: a larger c lets a path's cost "
        "overflow to inf)",
        error=SweepConfigError,
    )
    seed = _ints("seed", data.get("seed", 0), 0)
    chunk = _ints("chunk_size", data.get("chunk_size", DEFAULT_CHUNK), 1)
    retries = _ints("retries", data.get("retries", 2), 0)
    for key, val in (("seed", seed), ("chunk_size", chunk), ("retries", retries)):
        if len(val) != 1:
            raise SweepConfigError(f"config key {key!r} is a list: give one int.")
    n_uavs = _ints("n_uavs", data.get("n_uavs", 3), 1)
    ks = _ints("k", data.get("k", 1), 1)
    if min(ks) > max(n_uavs):
        raise SweepConfigError(
            f"config has no cells: every k {list(ks)} exceeds every n_uavs {list(n_uavs)} "
            "(at least k of m must arrive): give some k <= n_uavs."
        )
    return SweepConfig(
        scenarios=scenarios,
        strategies=tuple(dict.fromkeys(strategies)),
        n_uavs=n_uavs,
        k=ks,
        models=tuple(dict.fromkeys(models)),
        episodes=_ints("episodes", data.get("episodes", 10000), 0),
        c=float(c),
        seed=seed[0],
        chunk_size=chunk[0],
        retries=retries[0],
    )


def load_config(path: str | os.PathLike) -> SweepConfig:
    """Read a sweep config file: YAML (needs PyYAML) or, for ``*.json``, JSON."""
    path = FilePath(path)
    name = os.fspath(path)
    if not path.is_file():
        raise SweepConfigError(f"--config {name!r} is not a file: give a SWEEP.yaml.")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SweepConfigError(
            f"--config {name!r} is not UTF-8 text ({exc.reason} at byte {exc.start}): save it "
            "as UTF-8."
        ) from None
    try:
        if path.suffix.lower() == ".json":
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise SweepConfigError(f"--config {name!r} is not valid JSON: {exc}.") from None
            except ValueError as exc:  # e.g. an integer of more digits than Python converts
                raise SweepConfigError(f"--config {name!r}: {exc}.") from None
        else:
            data = _read_yaml(name, text)
        return parse_config(data)
    except RecursionError:
        raise SweepConfigError(
            f"--config {name!r} is nested too deeply: a sweep config is a flat mapping of "
            "keys to values and lists."
        ) from None
    except SweepConfigError as exc:
        if name in str(exc):
            raise
        raise SweepConfigError(f"--config {name!r}: {exc}") from None


def _read_yaml(name: str, text: str) -> Any:
    try:
        import yaml
    except ImportError:
        raise SweepConfigError(
            f"--config {name!r} is YAML, and reading YAML needs PyYAML, which is not "
            "installed: pip install 'uavthreat[ray]' (or pyyaml), or give the config as .json."
        ) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" (line {where.line + 1}, column {where.column + 1})" if where is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise SweepConfigError(
            f"--config {name!r} is not valid YAML{at}: {' '.join(str(problem).split())}"
        ) from None
    except ValueError as exc:  # e.g. a date that is not one, 2020-13-45
        raise SweepConfigError(f"--config {name!r} is not valid YAML: {exc}") from None
