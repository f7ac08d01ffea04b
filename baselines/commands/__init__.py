"""The ``uavthreat`` subcommands, one module each (listed in :data:`baselines.cli.COMMANDS`).

A command module exposes ``add_parser(subparsers) -> None`` (adds its subparser) and
``run(args) -> int`` (the exit code). It is thin: it parses the options, calls the library
modules of :mod:`baselines` that do the work, prints and writes the outputs.
"""
