"""The mission-planning page of ``uavthreat serve``: a small JSON API over the library.

Analysts load or paint a threat map, set origin and target, compare team strategies with
their exact and Monte Carlo numbers, fly a simulated episode and export an HTML report.
Needs the ``web`` extra (``pip install -e '.[web]'``: starlette, uvicorn). Modules:

- :mod:`baselines.web.mission`: the mission JSON, size limits, paths kept inside the root;
- :mod:`baselines.web.planning`: plans, refined curves, exact and Monte Carlo numbers;
- :mod:`baselines.web.replay`: one recorded episode on the simulator;
- :mod:`baselines.web.report`: the self-contained HTML report;
- :mod:`baselines.web.app`: the Starlette routes (docs/web.md lists them with their schemas).
"""

from .mission import MAX_SIDE, MAX_UAVS, Mission, WebError, mission_json, parse_mission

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
    """:func:`baselines.web.app.create_app` (imported lazily: it needs starlette)."""
    from .app import create_app as _create_app

    return _create_app(*args, **kwargs)
