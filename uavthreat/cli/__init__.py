"""The ``uavthreat`` command line: :func:`main` (the console script), one module per subcommand.

- :mod:`~uavthreat.cli.parser`: :func:`main`, the parser and :data:`~uavthreat.cli.parser.COMMANDS`,
  the list of subcommand modules;
- :mod:`~uavthreat.cli.args`: argument types and the shared ``--scenario`` / ``--set`` options;
- :mod:`~uavthreat.cli.train_settings`: ``train``'s ``--hp`` type and its configs' refusals
  named by their flags;
- one module per subcommand (``plan``, ``demo``, ``compare``, ``sweep``, ``train``, ``evaluate``,
  ``benchmark-rl`` in :mod:`~uavthreat.cli.benchmark_rl`, ``serve``), each with ``HELP``,
  ``add_arguments(parser)`` and ``run(args) -> int`` (the protocol of :mod:`~uavthreat.cli.parser`).
  A command module is thin: it parses its options, calls the library that does the work
  (:mod:`uavthreat.experiments`, :mod:`uavthreat.rlbench`, :mod:`baselines`, ...), prints and
  writes the outputs. It imports its heavy dependencies (torch, stable-baselines3, the web
  server) inside ``run``, so every command works with only the extras it needs.
"""

from uavthreat.cli.parser import main

__all__ = ["main"]
