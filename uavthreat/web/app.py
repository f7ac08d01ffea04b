"""The JSON API and the page of ``uavthreat serve`` (Starlette; docs/web.md has the schemas).

==========================  ==============================================================
``GET  /``                  the planning page (``static/index.html``; JS and CSS in ``static/``)
``GET  /api/info``          version, limits, strategies, models, scenario names, first mission
``POST /api/load``          a named scenario with parameters, or a ``.npz`` file -> mission
``POST /api/upload``        the bytes of a ``.npz`` scenario file (request body) -> mission
``POST /api/save``          write the mission as ``.npz`` inside the server's directory
``POST /api/download``      the mission as ``.npz`` bytes
``POST /api/fuse``          sensor readings through Eq. 1 (``occupancy_posterior``)
``POST /api/plan``          team paths per strategy, refined curves, exact numbers
``POST /api/evaluate``      exact numbers (and a Monte Carlo run) of given paths
``POST /api/montecarlo``    start a Monte Carlo job of the plans; ``GET /api/jobs/{id}`` polls
``POST /api/simulate``      fly one episode (reference policy or RL model) -> recorded frames
``POST /api/export``        the self-contained HTML report
==========================  ==============================================================

Bad input gets a 4xx with ``{"error": message}``; the work runs in a thread pool so the
event loop keeps answering while a plan or replay is computed.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from planners.team.strategies import STRATEGIES
from uavthreat.web.export import export_html, package_version
from uavthreat.web.mission import (
    MAX_SIDE,
    MAX_UAVS,
    PARAMETER_HINTS,
    Mission,
    WebError,
    check_scenario_params,
    mission_from_scenario,
    mission_json,
    mission_scenario,
    parse_mission,
    require,
    safe_path,
    scenario_from_source,
)
from uavthreat.web.plans import (
    ALL,
    MAX_EPISODES,
    Job,
    JobBoard,
    check_mc,
    check_paths,
    evaluate_exact,
    evaluate_monte_carlo,
    plan_strategies,
)
from uavthreat.web.replay import MAX_STEPS, simulate
from uavthreat_env import RISK_MODELS, Scenario, occupancy_posterior
from uavthreat_env.scenarios import load_scenario, save_scenario, scenario_names
from uavthreat_env.validation import check_probabilities, check_probability

__all__ = ["create_app", "STATIC_DIR", "MAX_BODY", "SafeJSONResponse"]

STATIC_DIR = FilePath(__file__).with_name("static")
#: Largest request body [bytes]: a 500x500 mission is about 5 MB of JSON.
MAX_BODY = 32 * 1024 * 1024


async def _body(request: Request) -> bytes:
    size = request.headers.get("content-length")
    if size is not None and size.isdigit() and int(size) > MAX_BODY:
        raise WebError(f"the request body has {size} bytes: the limit is {MAX_BODY}.", 413)
    chunks, total = [], 0
    async for chunk in request.stream():
        total += len(chunk)
        if total > MAX_BODY:
            raise WebError(f"the request body exceeds {MAX_BODY} bytes.", 413)
        chunks.append(chunk)
    return b"".join(chunks)


async def _json(request: Request) -> dict[str, Any]:
    raw = await _body(request)
    try:
        data = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise WebError(f"the request body is not JSON: {exc}.") from None
    if not isinstance(data, dict):
        raise WebError(f"the request body is a JSON {type(data).__name__}, not an object.")
    return data


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities replaced by ``None`` (JSON has no such numbers)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


class SafeJSONResponse(JSONResponse):
    """JSON with non-finite numbers as ``null`` (e.g. the exposure of a UAV killed for sure)."""

    def render(self, content: Any) -> bytes:
        try:
            return super().render(content)
        except ValueError:  # only then pay for the walk over the content
            return super().render(_finite(content))


def _error(exc: Exception) -> JSONResponse:
    status = exc.status if isinstance(exc, WebError) else 400
    return JSONResponse({"error": str(exc)}, status_code=status)


def _endpoint(work: Callable[..., Any], *, raw: bool = False):
    """A POST endpoint running ``work(body)`` in the thread pool; errors become 4xx JSON."""

    async def endpoint(request: Request) -> Response:
        try:
            body = await (_body(request) if raw else _json(request))
            result = await run_in_threadpool(work, body)
        except (ValueError, OSError) as exc:  # library errors are ValueErrors naming the input
            return _error(exc if isinstance(exc, ValueError) else WebError(str(exc), 400))
        if isinstance(result, Response):
            return result
        return SafeJSONResponse(result)

    return endpoint


class WebApp:
    """The server's state: its directory, the first mission and the Monte Carlo jobs."""

    def __init__(self, root: FilePath, first: Mission) -> None:
        self.root = root
        self.first = first
        self.jobs = JobBoard()

    # ------------------------------------------------------------------ missions
    def info(self) -> dict[str, Any]:
        return {
            "version": package_version(),
            "root": os.fspath(self.root),
            "limits": {
                "max_side": MAX_SIDE,
                "max_uavs": MAX_UAVS,
                "max_episodes": MAX_EPISODES,
                "max_steps": MAX_STEPS,
                "max_body": MAX_BODY,
            },
            "strategies": [*STRATEGIES, ALL],
            "models": list(RISK_MODELS),
            "scenarios": scenario_names(),
            "parameter_hints": PARAMETER_HINTS,
            "mission": mission_json(self.first),
        }

    def load(self, body: dict) -> dict[str, Any]:
        if "file" in body:
            path = safe_path(self.root, body["file"], suffix=".npz", must_exist=True)
            source = {"file": os.fspath(path.relative_to(self.root))}
        else:
            name, params = check_scenario_params(require(body, "scenario"), body.get("params"))
            source = {"scenario": name, "params": params}
        sc = scenario_from_source(source, self.root)
        return {"mission": mission_json(mission_from_scenario(sc, source)), **_extras(sc)}

    def upload(self, raw: bytes) -> dict[str, Any]:
        if not raw:
            raise WebError("the upload is empty: send the bytes of a .npz scenario file.")
        with tempfile.TemporaryDirectory() as tmp:
            path = FilePath(tmp) / "upload.npz"
            path.write_bytes(raw)
            sc = load_scenario(path)
        return {"mission": mission_json(mission_from_scenario(sc, None)), **_extras(sc)}

    def _scenario(self, body: dict) -> Scenario:
        mission = parse_mission(require(body, "mission"))
        m = body.get("n_uavs")
        return mission_scenario(mission, self.root, n_uavs=m if isinstance(m, int) else None)

    def save(self, body: dict) -> dict[str, Any]:
        path = safe_path(self.root, require(body, "path"), suffix=".npz")
        sc = self._scenario(body)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_scenario(sc, path)
        rel = os.fspath(path.relative_to(self.root))
        return {"path": rel, "bytes": path.stat().st_size}

    def download(self, body: dict) -> Response:
        sc = self._scenario(body)
        with tempfile.TemporaryDirectory() as tmp:
            path = FilePath(tmp) / "mission.npz"
            save_scenario(sc, path)
            data = path.read_bytes()
        name = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in sc.name) or "mission"
        return Response(
            data,
            media_type="application/octet-stream",
            headers={"content-disposition": f'attachment; filename="{name}.npz"'},
        )

    def fuse(self, body: dict) -> dict[str, Any]:
        readings = require(body, "readings")
        if not isinstance(readings, list) or len(readings) > 1000:
            raise WebError("readings must be a list of at most 1000 probabilities P(E | X_j).")
        r = check_probabilities("readings", readings, (len(readings),), error=WebError)
        prior = check_probability("prior", body.get("prior", 0.5), error=WebError)
        lethality = check_probability("lethality", body.get("lethality", 1.0), error=WebError)
        post = float(occupancy_posterior(r.reshape(-1, 1), prior)[0])
        # latent model: an adversary present with P(E) kills with P(S|E) = lethality (Eq. 2)
        return {"p_occupied": post, "p_kill": post * lethality}

    # ------------------------------------------------------------------ plans and numbers
    def plan(self, body: dict) -> dict[str, Any]:
        mission = parse_mission(require(body, "mission"))
        return plan_strategies(mission, body.get("team"))

    def evaluate(self, body: dict) -> dict[str, Any]:
        mission = parse_mission(require(body, "mission"))
        paths = check_paths(mission, require(body, "paths"))
        out: dict[str, Any] = {"exact": evaluate_exact(mission, paths)}
        if body.get("monte_carlo") is not None:
            settings = check_mc(body["monte_carlo"], mission)
            out["monte_carlo"] = {
                model: evaluate_monte_carlo(mission, paths, settings, model)
                for model in RISK_MODELS
            }
        return out

    def montecarlo(self, body: dict) -> dict[str, Any]:
        mission = parse_mission(require(body, "mission"))
        settings = check_mc(body.get("monte_carlo", {}), mission)
        planned = plan_strategies(mission, body.get("team"))
        plans = {s: p["paths"] for s, p in planned["plans"].items() if "paths" in p}
        if not plans:
            raise WebError("no strategy found a plan: there is nothing to simulate.")
        return self.jobs.submit(Job(mission, plans, settings)).to_dict()

    def simulate(self, body: dict) -> dict[str, Any]:
        mission = parse_mission(require(body, "mission"))
        return simulate(mission, body, self.root)

    def export(self, body: dict) -> Response:
        mission = parse_mission(require(body, "mission"))
        planned = plan_strategies(mission, body.get("team"))
        mc = body.get("monte_carlo_result")
        if mc is not None and not isinstance(mc, dict):
            raise WebError("monte_carlo_result must be the 'result' of a finished job or null.")
        seed = body.get("seed")
        seed = seed if isinstance(seed, int) and not isinstance(seed, bool) else None
        return HTMLResponse(export_html(mission, planned, mc, seed))


def _extras(sc: Scenario) -> dict[str, Any]:
    """What a loaded scenario carries beyond the map (shown on the page)."""
    return {
        "n_uavs": int(sc.n_uavs),
        "events": len(sc.events),
        "threat_speed": float(sc.threat_speed),
        "patrols": len(sc.patrols),
        "time_limit": sc.time_limit,
    }


def create_app(root: str | os.PathLike | None = None, scenario: str = "paper") -> Starlette:
    """The Starlette app serving the page and the API.

    Parameters
    ----------
    root : path, optional
        The only directory the server reads and writes files in (default: the current one).
    scenario : str
        The mission shown when the page opens: a registered scenario name (default the §8
        ``paper``) or the path of a ``.npz`` scenario file (read once, wherever it is).
    """
    base = FilePath(os.getcwd() if root is None else root).resolve()
    if not base.is_dir():
        raise WebError(f"root={os.fspath(base)!r} is not a directory.")
    if isinstance(scenario, str) and scenario.endswith(".npz"):
        path = FilePath(scenario).resolve()
        source = {"file": os.fspath(path.relative_to(base))} if path.is_relative_to(base) else None
        first_mission = mission_from_scenario(load_scenario(path), source)
    else:
        source = {"scenario": scenario, "params": {}}
        first_mission = mission_from_scenario(scenario_from_source(source, base), source)
    app_state = WebApp(base, first_mission)

    async def index(request: Request) -> Response:
        return FileResponse(STATIC_DIR / "index.html")

    async def info(request: Request) -> Response:
        return JSONResponse(await run_in_threadpool(app_state.info))

    async def job(request: Request) -> Response:
        try:
            return JSONResponse(app_state.jobs.get(request.path_params["job_id"]).to_dict())
        except WebError as exc:
            return _error(exc)

    routes = [
        Route("/", index),
        Route("/api/info", info),
        Route("/api/jobs/{job_id}", job),
        Mount("/static", app=StaticFiles(directory=STATIC_DIR), name="static"),
    ]
    for name in (
        "load",
        "save",
        "download",
        "fuse",
        "plan",
        "evaluate",
        "montecarlo",
        "simulate",
        "export",
    ):
        routes.append(Route(f"/api/{name}", _endpoint(getattr(app_state, name)), methods=["POST"]))
    routes.append(Route("/api/upload", _endpoint(app_state.upload, raw=True), methods=["POST"]))
    app = Starlette(routes=routes)
    app.state.web = app_state
    return app
