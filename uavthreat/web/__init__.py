"""The mission-planning page of ``uavthreat serve``: a small JSON API over the library.

Analysts load or paint a threat map, set origin and target, compare team strategies with
their exact and Monte Carlo numbers, fly a simulated episode and export an HTML report.
Needs the ``web`` extra (``pip install -e '.[web]'``: starlette, uvicorn). Modules:

- :mod:`uavthreat.web.mission`: the mission JSON, size limits, paths kept inside the root;
- :mod:`uavthreat.web.uploads`: scenario files read in bounded memory;
- :mod:`uavthreat.web.edits`: a mission's P(S) sent as the cells an edit changed;
- :mod:`uavthreat.web.provenance`: the hashes tying every number to its mission and plan;
- :mod:`uavthreat.web.plans`: plans, refined curves, exact and Monte Carlo numbers;
- :mod:`uavthreat.web.jobs`: Monte Carlo, slow plans and replays off the request path;
- :mod:`uavthreat.web.replay`: one recorded episode on the simulator;
- :mod:`uavthreat.web.export`: the self-contained HTML report;
- :mod:`uavthreat.web.warmup`: the kernels compiled (or loaded) as the server starts;
- :mod:`uavthreat.web.guard`: who may talk to the server (Host, Origin, token);
- :mod:`uavthreat.web.bodies`: request bodies (size, depth), JSON answers, public messages;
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
