"""The ``uavthreat`` command line: ``uavthreat <command> [options]``.

Each command lives in its own module (:mod:`baselines.commands`) exposing ``add_parser(subparsers) -> None`` (which adds
one subparser) and ``run(args) -> int`` (the exit code). :data:`COMMANDS` lists those modules
by import name; adding a command is one line there. Modules are imported when the parser is
built, so a command module should import heavy dependencies (torch, ...) inside ``run``.

User errors never end in a traceback: argparse reports bad options, and a ``ValueError``
raised by a command (bad scenario, bad number, no path, a corrupt file) is printed as
``uavthreat: error: ...`` with exit code 2. An ``OSError`` (cannot write the output) exits
with code 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

__all__ = ["COMMANDS", "build_parser", "main"]

#: Subcommand modules, in the order ``uavthreat --help`` lists them.
COMMANDS: list[str] = [
    "baselines.commands.plan",
    "baselines.commands.demo",
    "baselines.commands.compare",
    "baselines.commands.sweep",
    "baselines.commands.train",
    "baselines.commands.evaluate",
    "baselines.commands.benchmark_rl",
    "baselines.commands.serve",
]


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("uavthreat")
    except Exception:  # not installed (running from a source tree)
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavthreat",
        description="Minimum-risk UAV path planning on threat probability maps.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="<command>")
    for name in COMMANDS:
        module = importlib.import_module(name)
        before = set(subparsers.choices)
        module.add_parser(subparsers)
        for added in set(subparsers.choices) - before:
            subparsers.choices[added].set_defaults(_run=module.run)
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
        parser.print_usage(sys.stderr)
        print(
            "uavthreat: error: give a command, e.g. 'uavthreat demo' (see uavthreat --help)",
            file=sys.stderr,
        )
        return 2
    try:
        return int(run(args) or 0)
    except ValueError as exc:
        print(f"uavthreat: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"uavthreat: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("uavthreat: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
