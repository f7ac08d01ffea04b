"""The mission-planning page of ``uavthreat serve``: a small JSON API over the library.

Analysts load or paint a threat map, set origin and target, compare team strategies with
their exact and Monte Carlo numbers, fly a simulated episode and export an HTML report.
Needs the ``web`` extra (``pip install -e '.[web]'``: starlette, uvicorn). Modules:

- :mod:`uavthreat.web.mission`: the mission JSON, size limits, paths kept inside the root;
- :mod:`uavthreat.web.plans`: plans, refined curves, exact and Monte Carlo numbers;
- :mod:`uavthreat.web.replay`: one recorded episode on the simulator;
- :mod:`uavthreat.web.export`: the self-contained HTML report;
- :mod:`uavthreat.web.app`: the Starlette routes (docs/web.md lists them with their schemas).
"""

from uavthreat.web.mission import MAX_SIDE, MAX_UAVS, Mission, WebError, mission_json, parse_mission

__all__ = [
    "MAX_SIDE",
    "MAX_UAVS",
    "Mission",
    "WebError",
    "create_app",
    "mission_json",
    "parse_mission",
]


def create_app(*args, **kwargs):
    """:func:`uavthreat.web.app.create_app` (imported lazily: it needs starlette)."""
    from uavthreat.web.app import create_app as _create_app

    return _create_app(*args, **kwargs)
