"""The paper's §8 demo (``uavthreat demo``, ``make demo``): Figures 6.5-6.9 and their tables.

- :mod:`~uavthreat.experiments.paper_demo.run`: :func:`~uavthreat.experiments.paper_demo.run.run_demo`,
  every step in order;
- :mod:`~uavthreat.experiments.paper_demo.section`: a section of the demo's report;
- :mod:`~uavthreat.experiments.paper_demo.dynamic`: the map change in flight (Figures 6.7, 6.8);
- :mod:`~uavthreat.experiments.paper_demo.turns`: the turn-limited step (§6, §9).
"""
