"""The experiments of the application: each a library function the commands call.

- :mod:`~uavthreat.experiments.planning`: plan a scenario's team and refine it (``uavthreat plan``);
- :mod:`~uavthreat.experiments.strategy_eval`: one strategy on one scenario, exact and Monte
  Carlo (shared by ``compare`` and ``sweep``); :mod:`~uavthreat.experiments.comparison`: the
  strategies side by side (``uavthreat compare``, §7);
- :mod:`~uavthreat.experiments.model_eval`: a trained model on its mission or on held-out maps
  (``uavthreat evaluate``); :mod:`~uavthreat.experiments.generalisation`: held-out map sets
  unlike the training maps (sizes, textures, densities, areas, walls, hex);
- :mod:`~uavthreat.experiments.closed_loop_study`: the closed-loop mission's references;
- :mod:`~uavthreat.experiments.sweeps`: strategy sweeps over many maps, locally or on Ray;
- :mod:`~uavthreat.experiments.paper_demo`: the paper's §8 figures and tables (``uavthreat demo``);
- :mod:`~uavthreat.experiments.figures`: the plots; :mod:`~uavthreat.experiments.tables`: markdown
  tables; :mod:`~uavthreat.experiments.scenario_params`: scenario parameters given by name.
"""
