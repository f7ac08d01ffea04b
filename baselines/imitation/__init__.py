"""Imitation of the planner.

- :mod:`~baselines.imitation.expert`: the reference's move for every UAV of a batch (one
  Bellman-Ford per map; the §7 team expert);
- :mod:`~baselines.imitation.heading_expert`: the heading-aware planner's turn for every
  turn-limited UAV (the (cell, heading) cost-to-go);
- :mod:`~baselines.imitation.dataset`: the labelled states;
- :mod:`~baselines.imitation.dagger`: behaviour cloning and DAgger on SB3's policy classes.
"""
