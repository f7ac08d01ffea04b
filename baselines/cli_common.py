"""Pieces shared by the ``uavthreat`` subcommands: scenario options, argument types, outputs.

Every subcommand module (:mod:`baselines.commands`: ``plan``, ``demo``, ``compare``, ...) uses these so that
``--scenario`` means the same everywhere: a registered name (``paper``, ``random-areas``,
``tiny``, ...) or the path of a ``.npz`` scenario file, with ``--set KEY=VALUE`` and
``--seed`` as factory parameters.
"""

from __future__ import annotations

import argparse
import csv
import inspect
import io
import json
import math
import os
import reprlib
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path as FilePath
from typing import Any

from uavthreat_env.atomic import write_text_atomic
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import BUILTIN_SCENARIOS, make_scenario, scenario_names
from uavthreat_env.validation import is_int

__all__ = [
    "add_scenario_arguments",
    "add_set_argument",
    "scenario_from_args",
    "build_scenario",
    "check_scenario_params",
    "short_repr",
    "parse_set",
    "non_negative_float",
    "positive_float",
    "positive_int",
    "prepare_out_dir",
    "write_json",
    "write_csv",
    "markdown_table",
    "seed_range",
]


# --------------------------------------------------------------------------- types
def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def non_negative_float(text: str) -> float:
    """argparse type: a finite float >= 0."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative: give a number >= 0")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not > 0: give a positive number")
    return value


def positive_int(text: str) -> int:
    """argparse type: an int >= 1."""
    try:
        value = int(text)
    except ValueError:  # also "1e3", "2.5"; int() refuses digits beyond sys.int_info too
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not >= 1")
    return value


def parse_set(text: str) -> tuple[str, object]:
    """argparse type for ``--set KEY=VALUE``; VALUE is read as JSON, else kept as a string.

    ``rows=50`` gives ``("rows", 50)``, ``grid=hex`` gives ``("grid", "hex")``, ``origin=[3,4]``
    a list. Dashes in KEY become underscores (``p-max`` = ``p_max``).
    """
    key, sep, raw = text.partition("=")
    key = key.strip().replace("-", "_")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(
            f"{short_repr(text, 40)} is not KEY=VALUE (e.g. rows=50 or grid=hex)"
        )
    try:
        value: object = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    except RecursionError:
        raise argparse.ArgumentTypeError(
            f"{short_repr(text, 40)}: the value is nested too deeply: give a number, a word or a "
            "short list"
        ) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise argparse.ArgumentTypeError(f"{short_repr(text, 40)}: {exc}") from None
    return key, value


# ----------------------------------------------------------------------- scenarios
def add_set_argument(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """Add the repeatable ``--set KEY=VALUE`` scenario parameter (into ``scenario_params``)."""
    parser.add_argument(
        "--set",
        dest="scenario_params",
        action="append",
        type=parse_set,
        default=[],
        metavar="KEY=VALUE",
        help=help
        or "scenario parameter, repeatable (e.g. --set rows=60 --set grid=hex for random-areas)",
    )


def add_scenario_arguments(parser: argparse.ArgumentParser, default: str = "paper") -> None:
    """Add ``--scenario``, ``--set`` and ``--seed`` to a subcommand's parser."""
    parser.add_argument(
        "--scenario",
        default=default,
        metavar="NAME|FILE.npz",
        help=f"a registered scenario ({', '.join(scenario_names())}) or a .npz scenario file (default: {default})",
    )
    add_set_argument(parser)
    parser.add_argument("--seed", type=int, default=None, help="seed of the scenario's random map")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the scenario named by ``args.scenario`` with ``--set`` and ``--seed`` parameters."""
    params = dict(getattr(args, "scenario_params", []) or [])
    if getattr(args, "seed", None) is not None:
        factory = BUILTIN_SCENARIOS.get(args.scenario)
        if factory is not None and "seed" not in inspect.signature(factory).parameters:
            raise ValueError(
                f"--seed {args.seed}: scenario {args.scenario!r} takes no parameter(s) ['seed'] "
                "(its map is fixed): drop --seed."
            )
        params["seed"] = args.seed
    name = args.scenario
    if not name.endswith(".npz") and os.path.isfile(name):
        raise ValueError(
            f"--scenario {name!r} is a file but not a .npz scenario file: give a FILE.npz or a name."
        )
    return build_scenario(name, params)


def short_repr(value: object, limit: int = 80) -> str:
    """``repr(value)`` cut to about ``limit`` characters, for error messages about user input."""
    r = reprlib.Repr()
    r.maxstring = r.maxother = limit
    r.maxlevel, r.maxlist, r.maxdict, r.maxtuple = 3, 6, 6, 6
    text = r.repr(value)
    return text if len(text) <= limit + 20 else text[:limit] + "...'"


def _conforms(value: object, hint: Any) -> bool:
    """Whether a JSON value fits a factory's annotation (int, float, str, bool, tuples, unions)."""
    if hint is Any or hint is inspect.Parameter.empty:
        return True
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return is_int(value)
    if hint is float:
        return (is_int(value) or isinstance(value, float)) and math.isfinite(value)
    if hint is str:
        return isinstance(value, str)
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_conforms(value, arm) for arm in typing.get_args(hint))
    if origin is tuple:
        arms = typing.get_args(hint)
        if not isinstance(value, (list, tuple)):
            return False
        if len(arms) == 2 and arms[1] is Ellipsis:
            return all(_conforms(v, arms[0]) for v in value)
        return len(value) == len(arms) and all(
            _conforms(v, a) for v, a in zip(value, arms, strict=True)
        )
    return True  # an annotation this check does not know: the factory decides


def _leaves(value: object) -> list:
    if isinstance(value, (list, tuple)):
        return [x for v in value for x in _leaves(v)]
    return [value]


def _hint_words(hint: Any) -> str:
    words = {int: "an int", float: "a finite number", str: "a string", bool: "true or false"}
    if hint in words:
        return words[hint]
    if hint is type(None):
        return "null"
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_hint_words(a) for a in typing.get_args(hint))
    if origin is tuple:
        arms = typing.get_args(hint)
        if arms and all(a is int for a in arms):
            return f"a list of {len(arms)} ints such as {[3, 4, 5, 6][: len(arms)]}"
    return str(hint)


def check_scenario_params(name: str, params: Mapping[str, object], prefix: str = "--set ") -> None:
    """Refuse parameters of a built-in scenario whose type does not fit its factory's signature.

    The factories check ranges (``rows >= 1``, a probability in ``(0, 1]``, ...); this check
    turns a value of the wrong kind (``origin=5`` for a ``(row, col)`` pair, ``walls=3`` for a
    flag, ``p_max=NaN``) into a ``ValueError`` naming the parameter, before the factory sees it.
    Scenarios registered by users and ``.npz`` files are not checked here. ``prefix`` starts
    the name of a parameter in the message (``--set rows=...``, ``scenarios[0].params.rows=...``).
    """
    factory = BUILTIN_SCENARIOS.get(name)
    if factory is None:
        return
    hints = typing.get_type_hints(factory)
    for key, value in params.items():
        hint = hints.get(key, Any)
        if not _conforms(value, hint):
            raise ValueError(
                f"{prefix}{key}={short_repr(value)}: scenario {name!r} takes {key} as "
                f"{_hint_words(hint)}."
            )
        # sizes and counts become numpy int64 (a seed may be any size)
        if key != "seed" and any(is_int(v) and abs(v) >= 2**63 for v in _leaves(value)):
            raise ValueError(
                f"{prefix}{key}={short_repr(value)}: scenario {name!r} takes no integer beyond "
                "64 bits: give a smaller number."
            )


def build_scenario(name: str, params: Mapping[str, object], prefix: str = "--set ") -> Scenario:
    """:func:`~uavthreat_env.scenarios.make_scenario` after :func:`check_scenario_params`."""
    check_scenario_params(name, params, prefix)
    return make_scenario(name, **params)


# ------------------------------------------------------------------------- outputs
def prepare_out_dir(out: str | os.PathLike) -> FilePath:
    """Create the output directory (and parents); ``ValueError`` if ``out`` is a file."""
    path = FilePath(out)
    try:
        if path.exists() and not path.is_dir():
            raise ValueError(
                f"--out {os.fspath(out)!r} is a file: give a directory for the outputs."
            )
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent is a file, no permission, a name too long, ...
        raise ValueError(
            f"--out {os.fspath(out)!r} cannot be created ({exc.strerror or exc}): give a "
            "directory that can be written."
        ) from None
    except ValueError as exc:
        if "--out" in str(exc):
            raise
        raise ValueError(f"--out {os.fspath(out)!r} is not a usable path: {exc}.") from None
    return path


def write_json(path: str | os.PathLike, data: object) -> None:
    """Write ``data`` as indented JSON, atomically."""
    write_text_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def write_csv(path: str | os.PathLike, rows: Iterable[Mapping[str, object]]) -> None:
    """Write dict rows as CSV (columns in order of first appearance), atomically."""
    rows = list(rows)
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buf.getvalue())


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4f}"
    return str(value)


def markdown_table(rows: Iterable[Mapping[str, object]]) -> str:
    """A GitHub-flavoured markdown table of dict rows (floats to 4 decimals)."""
    rows = list(rows)
    if not rows:
        return ""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    cells = [[_fmt(row.get(c, "")) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]

    def line(vals: list[str]) -> str:
        return "| " + " | ".join(v.ljust(w) for v, w in zip(vals, widths, strict=True)) + " |"

    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(columns), sep, *(line(r) for r in cells)])


def seed_range(text: str) -> tuple[int, int]:
    """argparse type: ``LO:HI`` (0 <= LO < HI), a half-open range of map seeds."""
    lo, sep, hi = text.partition(":")
    try:
        pair = (int(lo), int(hi))
    except ValueError:
        pair = None
    if not sep or pair is None or not 0 <= pair[0] < pair[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not LO:HI with 0 <= LO < HI (e.g. 0:10000)")
    return pair
