"""uavthreat: the application. The ``uavthreat`` command line, the experiments, the RL benchmark
and the mission-planning page, built on the policies (:mod:`baselines`), the planners
(:mod:`planners`) and the world (:mod:`uavthreat_env`).

- :mod:`uavthreat.cli`: the ``uavthreat`` command, one module per subcommand; the only place
  that parses arguments.
- :mod:`uavthreat.experiments`: planning a scenario, comparing strategies, evaluating models,
  the closed-loop study, sweeps, the paper's demo and the figures.
- :mod:`uavthreat.rlbench`: the RL benchmark (suites, protocol, scores, leaderboard).
- :mod:`uavthreat.web`: the mission-planning page (``uavthreat serve``).
"""
