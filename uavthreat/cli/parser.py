"""The ``uavthreat`` command line: ``uavthreat <command> [options]``.

Each command lives in its own module (:mod:`uavthreat.cli`) exposing ``HELP`` (its line in
``uavthreat --help``), ``add_arguments(parser) -> None`` (its options) and ``run(args) -> int``
(the exit code); the command's name is the module's, ``-`` for ``_``, and its description the
module's docstring (printed verbatim) unless it sets ``DESCRIPTION`` (wrapped). :data:`COMMANDS`
lists those modules by import name; adding a command is one line there. Modules are imported when the parser is
built, so a command module should import heavy dependencies (torch, ...) inside ``run``.

User errors never end in a traceback. Each is ONE line on stderr, ``uavthreat: error: ...``,
and exit code 2: a bad option (argparse, see :class:`CommandLineParser`), or a ``ValueError``
raised by a command (bad scenario, bad number, no path, a corrupt or undecodable file, a
config nested too deeply). The commands turn bad input into a ``ValueError`` where they read
it (:mod:`baselines.cli_common`, :mod:`uavthreat.experiments.sweeps.sweep_config`, ...); other exceptions
(``TypeError``, ``RecursionError``, ...) are bugs and keep their traceback. An ``OSError``
while writing the outputs (disk full, ...) and a ``MemoryError`` (a map too large for the
machine) are one line and exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import typing
from collections.abc import Sequence

from uavthreat.cli.args import add_command

__all__ = ["COMMANDS", "EXTRAS", "CommandLineParser", "build_parser", "error_line", "main"]

#: The optional dependencies and the extra of ``pyproject.toml`` that installs each: a command
#: that needs a missing one says which extra to install. Command modules import them inside
#: ``run``, so that ``uavthreat --help`` and every other command work without them.
EXTRAS = {
    "stable_baselines3": "rl",
    "sb3_contrib": "rl",
    "torch": "rl",
    "starlette": "web",
    "uvicorn": "web",
    "torchrl": "torchrl",
    "tensordict": "torchrl",
    "ray": "ray",
    "yaml": "ray",
}

#: Subcommand modules, in the order ``uavthreat --help`` lists them.
COMMANDS: list[str] = [
    "uavthreat.cli.plan",
    "uavthreat.cli.demo",
    "uavthreat.cli.compare",
    "uavthreat.cli.sweep",
    "uavthreat.cli.train",
    "uavthreat.cli.evaluate",
    "uavthreat.cli.benchmark_rl",
    "uavthreat.cli.serve",
]


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("uavthreat")
    except Exception:  # not installed (running from a source tree)
        return "unknown"


def error_line(message: object) -> str:
    """``uavthreat: error: MESSAGE`` on one line (newlines and runs of blanks collapsed)."""
    return "uavthreat: error: " + " ".join(str(message).split())


class CommandLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line, ``uavthreat: error: <command>: ...``.

    argparse prints the usage and then the message; the usage of a command with many options
    spans lines, so it is replaced by a pointer to ``--help``.
    """

    def error(self, message: str) -> typing.NoReturn:
        command = self.prog.removeprefix("uavthreat").strip()
        where = f"{command}: " if command else ""
        hint = f" (see {self.prog} --help)"
        self.exit(2, error_line(f"{where}{message}") + hint + "\n")


def build_parser() -> argparse.ArgumentParser:
    parser = CommandLineParser(
        prog="uavthreat",
        description="Minimum-risk UAV path planning on threat probability maps.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="<command>")
    for name in COMMANDS:
        module = importlib.import_module(name)
        description = getattr(module, "DESCRIPTION", None)
        p = add_command(
            subparsers,
            name.rsplit(".", 1)[1].replace("_", "-"),
            module.HELP,
            module.__doc__ if description is None else description,
            verbatim=description is None,
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``uavthreat`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed the usage and the message
        return exc.code if isinstance(exc.code, int) else 2
    run = getattr(args, "_run", None)
    if run is None:
        print(
            error_line("give a command, e.g. 'uavthreat demo' (see uavthreat --help)"),
            file=sys.stderr,
        )
        return 2
    try:
        return int(run(args) or 0)
    except ModuleNotFoundError as exc:  # an optional dependency of this command
        extra = EXTRAS.get((exc.name or "").split(".")[0])
        if extra is None:
            raise
        print(
            error_line(
                f"uavthreat {args.command} needs the {extra!r} extra ({exc}): install it with "
                f"pip install -c constraints.txt -e '.[{extra}]'"
            ),
            file=sys.stderr,
        )
        return 2
    except ValueError as exc:  # bad input, refused where it was read
        print(error_line(exc), file=sys.stderr)
        return 2
    except OSError as exc:
        print(error_line(exc), file=sys.stderr)
        return 1
    except MemoryError as exc:  # a map or batch too large for this machine
        print(
            error_line(
                f"out of memory ({exc or 'MemoryError'}): give a smaller map, fewer UAVs or "
                "episodes, or a smaller --chunk-size"
            ),
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        print("uavthreat: interrupted", file=sys.stderr)
        return 130
