"""Named mission scenarios, their registry, and the scenario file format (paper §8).

Scenarios (registered in :mod:`~uavthreat_env.scenarios.catalog`)
--------------------------------------------------------------------
``paper``          :func:`paper_section8`, the 30x30 map of §8 (Figures 6.5, 6.6, 6.9).
``paper-dynamic``  :func:`paper_dynamic`, the §8 map with a reported map change (Figures 6.7, 6.8).
``random-areas``   :func:`random_areas`, k random threat areas on any grid kind and size.
``tiny``           :func:`tiny`, a 5x7 map with a risky direct route and a zero-risk detour.
``barrier``        :func:`barrier`, a threat band across the region that every route crosses.
``closed-loop``    :func:`closed_loop`, a mission where reacting to a teammate's loss pays.

:func:`make_scenario` builds a scenario by name, or loads it when given the path of a ``.npz``
scenario file; :func:`register_scenario` adds one. The file format is described in
:mod:`~uavthreat_env.scenarios.files` (:func:`save_scenario`, :func:`load_scenario`).

Modules: ``registry`` (the registry), ``files`` (file format), ``areas`` (threat areas),
``common`` (helpers of the generators), the generators ``paper`` (the §8 map and its dynamic
variant), ``synthetic``, ``threat_band`` and ``closed_loop_mission``, and ``catalog`` (the
registrations).
"""

from ..scenario import MapEvent, Scenario, ScenarioError
from .areas import ThreatArea, paint_areas
from .catalog import BUILTIN_SCENARIOS, register_builtin_scenarios
from .closed_loop_mission import ClosedLoopScenario, closed_loop
from .common import GRID_KINDS
from .files import FORMAT_NAME, FORMAT_VERSION, ScenarioFileError, load_scenario, save_scenario
from .paper import DYNAMIC_AREAS, REPORT_CELLS, TRIGGERS, paper_dynamic, paper_section8
from .registry import make_scenario, register_scenario, scenario_names, unregister_scenario
from .synthetic import random_areas, tiny
from .threat_band import barrier

register_builtin_scenarios()

__all__ = [
    "ThreatArea",
    "paint_areas",
    "paper_section8",
    "paper_dynamic",
    "random_areas",
    "tiny",
    "barrier",
    "closed_loop",
    "ClosedLoopScenario",
    "register_scenario",
    "unregister_scenario",
    "make_scenario",
    "scenario_names",
    "save_scenario",
    "load_scenario",
    "ScenarioFileError",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "GRID_KINDS",
    "BUILTIN_SCENARIOS",
    "DYNAMIC_AREAS",
    "REPORT_CELLS",
    "TRIGGERS",
    # the scenario types, for convenience
    "MapEvent",
    "Scenario",
    "ScenarioError",
]
