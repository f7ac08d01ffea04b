"""Argument types and shared options of the ``uavthreat`` subcommands.

Every subcommand uses these so that ``--scenario`` means the same everywhere: a registered
name (``paper``, ``random-areas``, ``tiny``, ...) or the path of a ``.npz`` scenario file, with
``--set KEY=VALUE`` and ``--seed`` as factory parameters.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
from typing import Any

from planners.weights import MAX_C, MAX_PENALTY
from uavthreat.experiments.scenario_params import build_scenario, short_repr
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import BUILTIN_SCENARIOS, scenario_names
from uavthreat_env.validation import MAX_STEPS

__all__ = [
    "AppendEachKeyOnce",
    "add_command",
    "add_out_argument",
    "add_scenario_arguments",
    "add_team_arguments",
    "add_set_argument",
    "scenario_from_args",
    "scenario_params_of",
    "parse_set",
    "non_negative_float",
    "per_move_constant",
    "penalty_value",
    "positive_float",
    "positive_int",
    "count",
    "seed_range",
    "add_seeds_argument",
    "add_sim_argument",
    "sim_options",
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


def _at_most(text: str, limit: float, what: str) -> float:
    value = non_negative_float(text)
    if value > limit:
        raise argparse.ArgumentTypeError(
            f"{text!r} is above {limit:g}: a larger {what} lets a path's cost overflow to "
            f"inf; give a number in [0, {limit:g}]"
        )
    return value


def per_move_constant(text: str) -> float:
    """argparse type of ``--c``: a float in ``[0, MAX_C]`` (:data:`planners.weights.MAX_C`)."""
    return _at_most(text, MAX_C, "per-move constant")


def penalty_value(text: str) -> float:
    """argparse type of ``--penalty``: a float in ``[0, MAX_PENALTY]`` (:mod:`planners.weights`)."""
    return _at_most(text, MAX_PENALTY, "penalty")


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not > 0: give a positive number")
    return value


def _whole(text: str, lo: int) -> int:
    """An int in ``[lo, MAX_STEPS]`` (2**31 - 1: counts of episodes, steps, UAVs, workers and
    rounds are kept in 32-bit integers, and none needs more)."""
    try:
        value = int(text)
    except ValueError:  # also "1e3", "2.5"; int() refuses digits beyond sys.int_info too
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < lo:
        raise argparse.ArgumentTypeError(f"{text!r} is not >= {lo}")
    if value > MAX_STEPS:
        raise argparse.ArgumentTypeError(
            f"{short_repr(text, 24)} is above {MAX_STEPS} (2**31 - 1), the largest count "
            "the project takes"
        )
    return value


def positive_int(text: str) -> int:
    """argparse type: an int in ``[1, MAX_STEPS]``."""
    return _whole(text, 1)


def count(text: str) -> int:
    """argparse type: an int in ``[0, MAX_STEPS]``."""
    return _whole(text, 0)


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


class AppendEachKeyOnce(argparse.Action):
    """``action="append"`` for ``KEY=VALUE`` options (``--set``, ``--sim``, ``--hp``): a key
    given twice is an error, not the last value silently."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001
        items = list(getattr(namespace, self.dest, None) or [])
        key = values[0]
        if any(k == key for k, _ in items):
            parser.error(f"{option_string} {key} is given twice: give each key once")
        setattr(namespace, self.dest, [*items, values])


# ------------------------------------------------------------------------ commands
def add_command(
    subparsers: Any, name: str, help: str, description: str, *, verbatim: bool = False
) -> argparse.ArgumentParser:
    """Add the subcommand ``name`` (its ``help`` line in ``uavthreat --help``) and return its
    parser. ``verbatim``: the description is the command module's docstring, printed with its
    line breaks and literal blocks; otherwise argparse wraps it."""
    formatter = argparse.RawDescriptionHelpFormatter if verbatim else argparse.HelpFormatter
    return subparsers.add_parser(
        name, help=help, description=description, formatter_class=formatter
    )


def add_out_argument(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    """Add ``--out DIR``, the output directory: ``default``, or required when None."""
    if default is None:
        parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    else:
        parser.add_argument(
            "--out", default=default, metavar="DIR", help=f"output directory (default {default})"
        )


# ----------------------------------------------------------------------- scenarios
def add_set_argument(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """Add the repeatable ``--set KEY=VALUE`` scenario parameter (into ``scenario_params``)."""
    parser.add_argument(
        "--set",
        dest="scenario_params",
        action=AppendEachKeyOnce,
        type=parse_set,
        default=[],
        metavar="KEY=VALUE",
        help=help
        or "scenario parameter, repeatable (e.g. --set rows=60 --set grid=hex for random-areas)",
    )


def add_sim_argument(parser: argparse.ArgumentParser) -> None:
    """Add the repeatable ``--sim KEY=VALUE``: any field of :class:`~uavthreat_env.SimConfig`
    (``--sim kinematics=turn-limited``), validated as the Python API validates it."""
    parser.add_argument(
        "--sim",
        dest="sim_params",
        action=AppendEachKeyOnce,
        type=parse_set,
        default=[],
        metavar="KEY=VALUE",
        help="simulation option, repeatable: any SimConfig field (e.g. --sim kinematics=turn-limited "
        "--sim threat_speed=0.1); VALUE is read as JSON, else as a string",
    )


def sim_options(args: argparse.Namespace, flags: dict[str, str]) -> dict[str, object]:
    """The ``--sim`` options of ``args`` as SimConfig fields. A field with an option of its
    own (``flags``: field -> option, e.g. ``n_uavs`` -> ``--n-uavs``) is refused there, so that
    each setting has one name on the command line; an unknown field is refused naming the
    fields."""
    from uavthreat_env.config import option_names

    out: dict[str, object] = {}
    known = option_names()
    for key, value in getattr(args, "sim_params", []) or []:
        if key not in known:
            raise ValueError(
                f"--sim {key}={value!r}: {key!r} is not a simulation option; give one of "
                f"{sorted(known)}."
            )
        if key in flags:
            raise ValueError(f"--sim {key}={value!r}: give it as {flags[key]} instead.")
        if key in out:
            raise ValueError(f"--sim {key} is given twice: give each option once.")
        out[key] = value
    return out


def add_scenario_arguments(parser: argparse.ArgumentParser, default: str = "paper") -> None:
    """Add ``--scenario``, ``--set`` and ``--seed`` to a subcommand's parser."""
    parser.add_argument(
        "--scenario",
        default=default,
        metavar="NAME|FILE.npz",
        help=f"a registered scenario ({', '.join(scenario_names())}) or a .npz scenario file (default: {default})",
    )
    add_set_argument(parser)
    parser.add_argument(
        "--seed", type=count, default=None, help="seed of the scenario's random map"
    )


def add_team_arguments(parser: argparse.ArgumentParser, n_uavs: int | None, c: float) -> None:
    """Add the mission of the team commands (plan, compare): the scenario options
    (:func:`add_scenario_arguments`), ``--n-uavs``, the team size m (default ``n_uavs``; None:
    the scenario's), and ``--c``, the per-move constant of Eq. 7 (default ``c``; 0 is Eq. 6)."""
    add_scenario_arguments(parser)
    team = "the scenario's" if n_uavs is None else n_uavs
    parser.add_argument(
        "--n-uavs", type=positive_int, default=n_uavs, help=f"team size m (default: {team})"
    )
    parser.add_argument(
        "--c",
        type=per_move_constant,
        default=c,
        help=f"per-move constant of Eq. 7 (default {c:g}{': Eq. 6' if c == 0 else ''})",
    )


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the scenario named by ``args.scenario`` with ``--set`` and ``--seed`` parameters."""
    name = args.scenario
    if not name.endswith(".npz") and os.path.isfile(name):
        raise ValueError(
            f"--scenario {name!r} is a file but not a .npz scenario file: give a FILE.npz or a name."
        )
    return build_scenario(name, scenario_params_of(args))


def scenario_params_of(args: argparse.Namespace) -> dict[str, object]:
    """The factory parameters of ``args.scenario``: its ``--set`` pairs and ``--seed``."""
    params = dict(getattr(args, "scenario_params", []) or [])
    if getattr(args, "seed", None) is not None:
        factory = BUILTIN_SCENARIOS.get(args.scenario)
        if factory is not None and "seed" not in inspect.signature(factory).parameters:
            raise ValueError(
                f"--seed {args.seed}: scenario {args.scenario!r} takes no parameter(s) ['seed'] "
                "(its map is fixed): drop --seed."
            )
        if "seed" in params:
            raise ValueError(
                f"--seed {args.seed} and --set seed={params['seed']!r} both give the map's seed: "
                "give one of them."
            )
        params["seed"] = args.seed
    return params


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


def add_seeds_argument(parser: argparse.ArgumentParser, flag: str, help: str) -> None:
    """Add ``flag LO:HI``, a range of map seeds (:func:`seed_range`; default None: none)."""
    parser.add_argument(flag, type=seed_range, default=None, metavar="LO:HI", help=help)
