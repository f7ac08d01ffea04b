"""The JSON API and the page of ``uavthreat serve`` (Starlette; docs/web.md has the schemas).

===============================  ===========================================================
``GET  /``                       the planning page (``static/index.html``, with its token)
``GET  /api/info``               version, limits, strategies, models, scenarios, first mission,
                                 the token, the warm-up state
``GET  /api/health``             the warm-up state and the jobs queued or running
``POST /api/load``               a named scenario with parameters, or a ``.npz`` file -> mission
``POST /api/upload``             the bytes of a ``.npz`` scenario file (request body) -> mission
``POST /api/save``               write the mission as ``.npz`` inside the server's directory
``POST /api/download``           the mission as ``.npz`` bytes
``POST /api/fuse``               sensor readings through Eq. 1 (``occupancy_posterior``)
``POST /api/plan``               team paths per strategy, refined curves, exact numbers
``POST /api/evaluate``           exact numbers (and a Monte Carlo run) of given paths
``POST /api/montecarlo``         start a Monte Carlo job of the plans
``GET  /api/jobs/{id}``          a job's state, progress and (when done) result
``POST /api/jobs/{id}/cancel``   stop a job at its next step
``POST /api/simulate``           fly one episode (reference policy or RL model) -> frames
``POST /api/export``             the self-contained HTML report
===============================  ===========================================================

Every request passes :class:`uavthreat.web.guard.Guard` (Host, Origin, token, body type).
Bad input gets a 4xx with ``{"error": message}`` naming the field, without internals (no
numpy reprs, no paths outside the server's directory); a 500 is a bug and is logged with its
traceback. JSON bodies are at most :data:`MAX_JSON_BODY` bytes (uploads :data:`MAX_BODY`) and
:data:`MAX_DEPTH` levels deep.

Work: at most :data:`ADMITTED` POST requests are read and parsed at once, the fast plans of
edits run on :data:`FAST_WORKERS` threads (small ones on the event loop), and Monte Carlo,
``optimize``, replays, reports
and Monte Carlo checks of given paths run as jobs (:mod:`uavthreat.web.jobs`), so the event
loop keeps answering ``/api/info`` and job polls while the machine computes.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
from collections.abc import AsyncIterator, Callable
from functools import partial
from pathlib import Path as FilePath
from typing import Any

import anyio
from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.middleware import Middleware
from starlette.requests import ClientDisconnect, Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from planners.team.strategies import STRATEGIES
from uavthreat.web.bodies import (
    MAX_BODY,
    MAX_DEPTH,
    MAX_JSON_BODY,
    SafeJSONResponse,
    parse_json,
    public_message,
    read_body,
)
from uavthreat.web.edits import PKillStore
from uavthreat.web.export import export_html, package_version, verify_monte_carlo
from uavthreat.web.guard import LOOPBACK_NAMES, TOKEN_HEADER, Guard, new_token
from uavthreat.web.jobs import INTERNAL_ERROR, Job, JobBoard
from uavthreat.web.mission import (
    MAX_AREA_CELLS,
    MAX_SEED,
    MAX_SIDE,
    MAX_UAVS,
    PARAMETER_HINTS,
    Mission,
    WebError,
    check_keys,
    check_scenario_params,
    check_team,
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
    SLOW_STRATEGIES,
    MonteCarloStore,
    check_mc,
    check_paths,
    evaluate_exact,
    evaluate_work,
    mc_batches,
    monte_carlo_work,
    plan_strategies,
    plan_work,
    strategies_of,
)
from uavthreat.web.provenance import mission_hash, plan_hash
from uavthreat.web.replay import MAX_STEPS, SIMULATE_KEYS, simulate
from uavthreat.web.uploads import (
    attachment_header,
    read_scenario_file,
    save_error,
    scenario_file_error,
)
from uavthreat.web.warmup import WarmUp
from uavthreat_env import RISK_MODELS, Scenario, occupancy_posterior
from uavthreat_env.scenarios import ScenarioFileError, save_scenario, scenario_names
from uavthreat_env.validation import check_int, check_probabilities, check_probability

__all__ = ["create_app", "STATIC_DIR"]

STATIC_DIR = FilePath(__file__).with_name("static")
#: POST requests read, parsed and computed at once (the others wait before their body is read).
ADMITTED = 8
#: Threads for the fast work of requests (plans of the edits, loads, saves).
FAST_WORKERS = 2
#: A plan request of at most this many bytes and map cells, when no other request is in work,
#: runs on the event loop itself: the kernels hold the GIL anyway, and on a busy machine the
#: two thread hops cost more than such a plan (a 200x200 map plans in a few ms; an edit sends
#: only its changed cells). With other requests in work it goes to the threads, so the loop
#: keeps answering (GET /api/info) between their kernels. The team counts too: at most
#: INLINE_WORK map cells times single-UAV plans (8 UAVs on 200x200 plan in about 45 ms; a
#: penalty sweep is 11 plans per UAV, so such a team on that map goes to the threads).
INLINE_BODY = 256 * 1024
INLINE_CELLS = 200 * 200
INLINE_WORK = 8 * INLINE_CELLS
_TOKEN_SLOT = "__UAVTHREAT_TOKEN__"
_log = logging.getLogger("uavthreat.web")


class Pending:
    """A request answered by a job's result: the endpoint queues the job and awaits it on the
    event loop (:meth:`JobBoard.run`; ``supersede`` cancels the kind's other jobs, as a new
    Monte Carlo job does); the job is cancelled if the client leaves meanwhile."""

    def __init__(
        self, job: Job, respond: Callable[[Any], Any] | None = None, *, supersede: bool = False
    ) -> None:
        self.job = job
        self.respond = respond or (lambda value: value)
        self.supersede = supersede


# ------------------------------------------------------------------------------ the state
class WebApp:
    """The server's state: its directory, the first mission, the jobs and their reports."""

    def __init__(self, root: FilePath, first: Mission, *, warmup: bool = True) -> None:
        self.root = root
        self.first = first
        self.first_json = mission_json(first)
        self.first_hash = mission_hash(first)
        self.token = new_token()
        self.jobs = JobBoard(sanitize=lambda text: public_message(text, root))
        self.mc_store = MonteCarloStore()
        self.p_kill_store = PKillStore()
        self.admission = anyio.CapacityLimiter(ADMITTED)
        self.fast = anyio.CapacityLimiter(FAST_WORKERS)
        self.warmup = WarmUp(root).start() if warmup else None

    def error(self, exc: Exception) -> JSONResponse:
        status = exc.status if isinstance(exc, WebError) else 400
        return JSONResponse({"error": public_message(str(exc), self.root)}, status_code=status)

    def mission(self, body: dict) -> Mission:
        """The request's mission (its P(S) possibly sent as changes, :mod:`uavthreat.web.edits`)."""
        return parse_mission(self.p_kill_store.expand(require(body, "mission")))

    # ------------------------------------------------------------------ info
    def warmup_status(self) -> dict[str, Any]:
        if self.warmup is None:
            return {
                "state": "ready",
                "step": "",
                "done": 0,
                "total": 0,
                "elapsed": 0.0,
                "error": None,
            }
        return self.warmup.status()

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
                "max_json_body": MAX_JSON_BODY,
                "max_depth": MAX_DEPTH,
                "max_seed": MAX_SEED,
                "max_area_cells": MAX_AREA_CELLS,
            },
            "strategies": [*STRATEGIES, ALL],
            "models": list(RISK_MODELS),
            "scenarios": scenario_names(),
            "parameter_hints": PARAMETER_HINTS,
            "mission": self.first_json,
            "mission_hash": self.first_hash,
            "token": self.token,
            "token_header": TOKEN_HEADER,
            "warmup": self.warmup_status(),
        }

    def health(self) -> dict[str, Any]:
        return {"warmup": self.warmup_status(), "jobs": self.jobs.counts()}

    # ------------------------------------------------------------------ missions
    def load(self, body: dict) -> dict[str, Any]:
        check_keys(body, ("scenario", "params", "file"))
        if "file" in body:
            path = safe_path(self.root, body["file"], suffix=".npz", must_exist=True)
            rel = os.fspath(path.relative_to(self.root))
            source = {"file": rel}
            try:
                sc = scenario_from_source(source, self.root)
            except ScenarioFileError as exc:
                raise scenario_file_error(exc, path, repr(rel)) from None
            given = "file"
        else:
            name, params = check_scenario_params(require(body, "scenario"), body.get("params"))
            source = {"scenario": name, "params": params}
            sc = scenario_from_source(source, self.root)
            given = "params" if "n_uavs" in params else "default"
        out = {"mission": mission_json(mission_from_scenario(sc, source)), **_extras(sc)}
        return {**out, "n_uavs_source": given}

    def upload(self, raw: bytes) -> dict[str, Any]:
        if not raw:
            raise WebError("the upload is empty: send the bytes of a .npz scenario file.")
        with tempfile.TemporaryDirectory() as tmp:
            path = FilePath(tmp) / "upload.npz"
            path.write_bytes(raw)
            sc = read_scenario_file(path, "the uploaded file")
        out = {"mission": mission_json(mission_from_scenario(sc, None)), **_extras(sc)}
        return {**out, "n_uavs_source": "file"}

    def _scenario(self, body: dict) -> Scenario:
        mission = self.mission(body)
        m = body.get("n_uavs")
        if m is not None:
            m = check_int("n_uavs", m, 1, MAX_UAVS, error=WebError)
        return mission_scenario(mission, self.root, n_uavs=m)

    def save(self, body: dict) -> dict[str, Any]:
        check_keys(body, ("mission", "path", "n_uavs"))
        value = require(body, "path")
        path = safe_path(self.root, value, suffix=".npz")
        sc = self._scenario(body)
        made = [d for d in path.parents if not d.exists()]  # the directories this save makes
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            save_scenario(sc, path)
        except BaseException as exc:
            for d in made:  # deepest first; a directory someone filled meanwhile stays
                with contextlib.suppress(OSError):
                    d.rmdir()
            if isinstance(exc, OSError):
                raise save_error(exc, value, path, self.root) from None
            raise
        rel = os.fspath(path.relative_to(self.root))
        return {"path": rel, "bytes": path.stat().st_size}

    def download(self, body: dict) -> Response:
        check_keys(body, ("mission", "n_uavs"))
        sc = self._scenario(body)
        with tempfile.TemporaryDirectory() as tmp:
            path = FilePath(tmp) / "mission.npz"
            save_scenario(sc, path)
            data = path.read_bytes()
        return Response(
            data,
            media_type="application/octet-stream",
            headers={"content-disposition": attachment_header(sc.name, ".npz")},
        )

    def fuse(self, body: dict) -> dict[str, Any]:
        check_keys(body, ("readings", "prior", "lethality"))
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
    def plan(self, body: dict) -> Any:
        check_keys(body, ("mission", "team", "background"))
        mission = self.mission(body)
        team = body.get("team")
        settings = check_team(team)
        names = strategies_of(settings["strategy"])
        digest = mission_hash(mission)
        background = _flag(body, "background")
        # the base of the next edit, in every answer: at once, a job's result and its meta
        hashes = {"mission_hash": digest, "p_kill_hash": self.p_kill_store.add(mission.p_kill)}
        if not background and not SLOW_STRATEGIES.intersection(names):
            return {**plan_strategies(mission, team, digest=digest), **hashes}
        job = Job(
            "plan",
            lambda job: {**plan_strategies(mission, team, job=job, digest=digest), **hashes},
            total=len(names),
            settings=settings,
            meta=hashes,
        )
        return self.jobs.submit(job).to_dict() if background else Pending(job)

    def evaluate(self, body: dict) -> Any:
        check_keys(body, ("mission", "paths", "monte_carlo", "background"))
        mission = self.mission(body)
        paths = check_paths(mission, require(body, "paths"))
        digest = mission_hash(mission)
        hashes = {"mission_hash": digest, "plan_hash": plan_hash(digest, paths)}
        background = _flag(body, "background")
        if body.get("monte_carlo") is None:
            if background:
                raise WebError("background=true needs monte_carlo: exact numbers come at once.")
            return {"exact": evaluate_exact(mission, paths), **hashes}
        settings = check_mc(body["monte_carlo"], mission)
        # a Monte Carlo job as the page's: a step per simulator batch, cancelled by a newer
        # Monte Carlo job, by POST /api/jobs/{id}/cancel or when its client leaves
        work = evaluate_work(mission, paths, settings, self.mc_store, hashes)
        job = Job(
            "montecarlo",
            work,
            total=len(RISK_MODELS) * mc_batches(mission, len(paths), settings),
            settings=settings,
            meta=hashes,
        )
        if background:
            return self.jobs.submit(job, supersede=True).to_dict()
        return Pending(job, supersede=True)

    def montecarlo(self, body: dict) -> dict[str, Any]:
        check_keys(body, ("mission", "team", "monte_carlo"))
        mission = self.mission(body)
        settings = check_mc(body.get("monte_carlo", {}), mission)
        team = body.get("team")
        check_team(team)
        work = monte_carlo_work(mission, team, settings, self.mc_store)
        job = Job(
            "montecarlo", work, settings=settings, meta={"mission_hash": mission_hash(mission)}
        )
        return self.jobs.submit(job, supersede=True).to_dict()

    def simulate(self, body: dict) -> Any:
        check_keys(body, SIMULATE_KEYS)
        mission = self.mission(body)
        digest = mission_hash(mission)
        job = Job(
            "simulate",
            lambda job: simulate(mission, body, self.root, job=job, digest=digest),
            meta={"mission_hash": digest},
        )
        return self.jobs.submit(job).to_dict() if _flag(body, "background") else Pending(job)

    def export(self, body: dict) -> Pending:
        check_keys(body, ("mission", "team", "seed", "monte_carlo_result", "monte_carlo_job"))
        mission = self.mission(body)
        team = body.get("team")
        check_team(team)
        submitted = body.get("monte_carlo_result")
        if body.get("monte_carlo_job") is not None:
            job_id = body["monte_carlo_job"]
            done = self.jobs.get(job_id) if isinstance(job_id, str) else None
            if done is None or done.kind != "montecarlo" or done.status != "done":
                raise WebError("monte_carlo_job must name a finished Monte Carlo job.", 409)
            submitted = done.result
        if submitted is not None and not isinstance(submitted, dict):
            raise WebError("monte_carlo_result must be the 'result' of a finished job or null.")
        seed = body.get("seed")
        if seed is not None:
            seed = check_int("seed", seed, 0, MAX_SEED, hint="the replay seed", error=WebError)
        digest = mission_hash(mission)

        def work(job: Job) -> str:
            planned = plan_strategies(mission, team, job=job, digest=digest)
            verified = verify_monte_carlo(planned, submitted, self.mc_store)
            return export_html(mission, planned, verified, replay_seed=seed)

        job = Job("plan", work, total=len(strategies_of(check_team(team)["strategy"])))
        return Pending(job, HTMLResponse)


def _flag(body: dict, key: str) -> bool:
    value = body.get(key, False)
    if not isinstance(value, bool):
        raise WebError(f"{key}={value!r} must be true or false.")
    return value


def _extras(sc: Scenario) -> dict[str, Any]:
    """What a loaded scenario carries beyond the map (shown on the page)."""
    return {
        "n_uavs": int(sc.n_uavs),
        "events": len(sc.events),
        "threat_speed": float(sc.threat_speed),
        "patrols": len(sc.patrols),
        "time_limit": sc.time_limit,
    }


# ------------------------------------------------------------------------------ routes
def _run(work: Callable[..., Any], raw: bytes, as_bytes: bool) -> Any:
    return work(raw if as_bytes else parse_json(raw))


def _small_plan(data: dict[str, Any]) -> bool:
    """A plan request whose mission has at most :data:`INLINE_CELLS` cells (or no mission) and
    whose team's fast strategies plan at most :data:`INLINE_WORK` cells x single-UAV plans."""
    mission = data.get("mission")
    grid = mission.get("grid") if isinstance(mission, dict) else None
    work = plan_work(data.get("team"))
    if not isinstance(grid, dict) or work is None:
        return True  # refused at once, or no map to plan
    rows, cols = grid.get("rows", 1), grid.get("cols", 1)
    if type(rows) is not int or type(cols) is not int:
        return False
    return rows * cols <= INLINE_CELLS and rows * cols * work <= INLINE_WORK


async def _client_left(request: Request) -> None:
    """Returns once the client has gone (its body is read: the server's next message is the
    disconnect, sent at the latest when the answer is complete)."""
    while (await request.receive())["type"] != "http.disconnect":
        pass


def _endpoint(
    state: WebApp,
    work: Callable[..., Any],
    *,
    raw: bool = False,
    inline: Callable[[dict[str, Any]], bool] | None = None,
):
    """A POST endpoint: admitted, read, parsed and run on the fast threads (on the event loop
    itself when ``inline`` says the work is small); a :class:`Pending` result is awaited;
    errors become JSON 4xx (a 500 is a bug, logged)."""

    async def endpoint(request: Request) -> Response:
        try:
            async with state.admission:
                body = await read_body(request, raw)
                alone = state.admission.borrowed_tokens == 1  # no other request in work
                if inline is not None and alone and len(body) <= INLINE_BODY:
                    data = parse_json(body)
                    if inline(data):
                        result = work(data)
                    else:
                        result = await anyio.to_thread.run_sync(work, data, limiter=state.fast)
                else:
                    result = await anyio.to_thread.run_sync(
                        partial(_run, work, body, raw), limiter=state.fast
                    )
            if isinstance(result, Pending):
                answer = await state.jobs.run(
                    result.job, supersede=result.supersede, left=partial(_client_left, request)
                )
                result = result.respond(answer)
        except ClientDisconnect:  # the client left mid-request: nobody reads an answer
            return Response(status_code=400)
        except (ValueError, OSError) as exc:  # library errors are ValueErrors naming the input
            return state.error(exc)
        except Exception:
            _log.exception("POST %s failed", request.url.path)
            return JSONResponse({"error": INTERNAL_ERROR}, status_code=500)
        if isinstance(result, Response):
            return result
        return SafeJSONResponse(result)

    return endpoint


async def _http_error(request: Request, exc: Exception) -> Response:
    status = exc.status_code if isinstance(exc, HTTPException) else 500
    if status == 405:
        message = f"{request.method} {request.url.path} is not allowed: see docs/web.md."
    elif status == 404:
        message = f"there is no {request.url.path}: see docs/web.md for the endpoints."
    else:
        message = str(getattr(exc, "detail", "")) or "request refused"
    return JSONResponse({"error": message}, status_code=status)


def create_app(
    root: str | os.PathLike | None = None,
    scenario: str = "paper",
    *,
    allowed_hosts: frozenset[str] | set[str] | None = None,
    warmup: bool = True,
) -> Starlette:
    """The Starlette app serving the page and the API.

    Parameters
    ----------
    root : path, optional
        The only directory the server reads and writes files in (default: the current one).
    scenario : str
        The mission shown when the page opens: a registered scenario name (default the §8
        ``paper``) or the path of a ``.npz`` scenario file (read once, wherever it is).
    allowed_hosts : set of str, optional
        ``Host`` names the server answers (:func:`uavthreat.web.guard.allowed_hosts`);
        default this machine's loopback names.
    warmup : bool
        Compile (or load) the numba kernels in a background thread at once (default).
    """
    base = FilePath(os.getcwd() if root is None else root).resolve()
    if not base.is_dir():
        raise WebError(f"root={os.fspath(base)!r} is not a directory.")
    if isinstance(scenario, str) and scenario.endswith(".npz"):
        path = FilePath(scenario).resolve()
        source = {"file": os.fspath(path.relative_to(base))} if path.is_relative_to(base) else None
        first_mission = mission_from_scenario(read_scenario_file(path, repr(scenario)), source)
    else:
        source = {"scenario": scenario, "params": {}}
        first_mission = mission_from_scenario(scenario_from_source(source, base), source)
    state = WebApp(base, first_mission, warmup=warmup)
    page = (STATIC_DIR / "index.html").read_text(encoding="utf-8").replace(_TOKEN_SLOT, state.token)

    async def index(request: Request) -> Response:
        return HTMLResponse(page, headers={"cache-control": "no-store"})

    async def info(request: Request) -> Response:
        return JSONResponse(state.info(), headers={"cache-control": "no-store"})

    async def health(request: Request) -> Response:
        return JSONResponse(state.health(), headers={"cache-control": "no-store"})

    async def job(request: Request) -> Response:
        try:
            found = state.jobs.get(request.path_params["job_id"])
            if request.method == "POST":
                found.cancel()
            return SafeJSONResponse(found.to_dict())
        except WebError as exc:
            return state.error(exc)

    routes = [
        Route("/", index),
        Route("/api/info", info),
        Route("/api/health", health),
        Route("/api/jobs/{job_id}", job),
        Route("/api/jobs/{job_id}/cancel", job, methods=["POST"]),
        Mount("/static", app=StaticFiles(directory=STATIC_DIR), name="static"),
    ]
    for name in ("load", "save", "download", "fuse", "evaluate", "montecarlo"):
        routes.append(
            Route(f"/api/{name}", _endpoint(state, getattr(state, name)), methods=["POST"])
        )
    plan = _endpoint(state, state.plan, inline=_small_plan)  # the edits' path
    routes.append(Route("/api/plan", plan, methods=["POST"]))
    for name in ("simulate", "export"):
        routes.append(
            Route(f"/api/{name}", _endpoint(state, getattr(state, name)), methods=["POST"])
        )
    routes.append(Route("/api/upload", _endpoint(state, state.upload, raw=True), methods=["POST"]))

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        try:
            yield
        finally:  # a running job stops at its next step instead of holding the exit
            state.jobs.shutdown()

    hosts = LOOPBACK_NAMES if allowed_hosts is None else allowed_hosts
    app = Starlette(
        routes=routes,
        middleware=[Middleware(Guard, hosts=hosts, token=state.token)],
        exception_handlers={404: _http_error, 405: _http_error},
        lifespan=lifespan,
    )
    app.state.web = state
    return app
