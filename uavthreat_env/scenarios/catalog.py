"""The one place that registers the built-in scenarios (Minigrid style: a loop over a table).

``paper``          :func:`~uavthreat_env.scenarios.paper.paper_section8`, the 30x30 map of §8.
``paper-dynamic``  :func:`~uavthreat_env.scenarios.paper.paper_dynamic`, the §8 map with
                   a map change reported during the flight (Figures 6.7, 6.8).
``random-areas``   :func:`~uavthreat_env.scenarios.synthetic.random_areas`, k random threat areas.
``tiny``           :func:`~uavthreat_env.scenarios.synthetic.tiny`, a 5x7 map for tests.
``barrier``        :func:`~uavthreat_env.scenarios.threat_band.barrier`, a band every route crosses.
``closed-loop``    :func:`~uavthreat_env.scenarios.closed_loop_mission.closed_loop`, a mission where
                   reacting to a teammate's loss beats the open-loop plan.
"""

from __future__ import annotations

from collections.abc import Callable

from ..scenario import Scenario
from .closed_loop_mission import closed_loop
from .paper import paper_dynamic, paper_section8
from .registry import register_scenario
from .synthetic import random_areas, tiny
from .threat_band import barrier

__all__ = ["BUILTIN_SCENARIOS", "register_builtin_scenarios"]

BUILTIN_SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "paper": paper_section8,
    "paper-dynamic": paper_dynamic,
    "random-areas": random_areas,
    "tiny": tiny,
    "barrier": barrier,
    "closed-loop": closed_loop,
}


def register_builtin_scenarios() -> None:
    """Register every scenario of :data:`BUILTIN_SCENARIOS` (again: replaces them if present)."""
    for name, factory in BUILTIN_SCENARIOS.items():
        register_scenario(name, factory, overwrite=True)
