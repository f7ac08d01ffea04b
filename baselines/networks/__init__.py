"""The map-wide networks.

- :mod:`~baselines.networks.planner_vin`: the planner-structured value-iteration network
  (a learned per-cell cost, then K rounds of the Bellman iteration of Eq. 8) and the standard VIN;
- :mod:`~baselines.networks.heading_vin`: value iteration on the (cell, heading) graph for
  turn-limited UAVs; :mod:`~baselines.networks.grid_vin`: a square-8 planner-vin flown on hex and
  square-4 grids;
- :mod:`~baselines.networks.team_vin`: the §7 team network (sequential penalties of the UAVs
  before it);
- :mod:`~baselines.networks.value_kernels`: their compiled value iteration and read-outs.
"""
