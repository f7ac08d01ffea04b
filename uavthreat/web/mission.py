"""The mission of the planning page as JSON, and the checks every request goes through.

A *mission* is what the page edits: a grid, the per-cell kill probability P(S) (Eq. 2), the
risk model, origin and target, and where the map came from (``source``). It is sent with
every request, so the server keeps no per-user state (docs/web.md gives the JSON schema)::

    {"name": "paper", "grid": {"kind": "square", "rows": 30, "cols": 30, "connectivity": 8,
     "cell_size": 1.0}, "p_kill": [900 numbers], "origin": [29, 29], "target": [2, 4],
     "model": "latent", "source": {"scenario": "paper", "params": {"seed": 0}}}

(``p_kill_b64``, base64 of the little-endian float64 values, may stand for ``p_kill``.)

This module turns such JSON into library values (:class:`Mission`, :class:`RiskMap`,
:class:`Scenario`) and back, refuses maps above :data:`MAX_SIDE` cells a side, and keeps file
access inside the directory the server was started in (:func:`safe_path`).
"""

from __future__ import annotations

import base64
import binascii
import inspect
import json
import math
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavthreat_env import RISK_MODELS, RiskMap, Scenario
from uavthreat_env.grid import Grid, GridError, grid_from_spec
from uavthreat_env.scenario import EndpointCells
from uavthreat_env.scenarios import load_scenario, make_scenario, random_areas, scenario_names
from uavthreat_env.validation import check_choice, check_int, check_probabilities, check_real

__all__ = [
    "WebError",
    "Mission",
    "MAX_SIDE",
    "MAX_UAVS",
    "MAX_SEED",
    "MAX_AREA_CELLS",
    "PARAMETER_HINTS",
    "parse_mission",
    "mission_json",
    "mission_from_scenario",
    "scenario_from_source",
    "mission_scenario",
    "check_scenario_params",
    "check_scenario_team",
    "check_team",
    "check_seed",
    "check_keys",
    "safe_path",
    "require",
    "MISSION_KEYS",
    "TEAM_KEYS",
]

#: Largest number of rows or columns a map may have (the page draws and replans every cell).
MAX_SIDE = 500
#: Largest team the page plans, evaluates and flies (the exact evaluator grows with m).
MAX_UAVS = 8
#: Most threat-area cells a scenario load paints (``k`` x rows x cols of ``random-areas``;
#: about a second of one worker: 40 areas on a 500x500 map, 1000 on 100x100).
MAX_AREA_CELLS = 10_000_000
#: Largest seed the page takes: its numbers are JavaScript doubles, exact up to 2**53.
MAX_SEED = 2**53 - 1
_CACHE_SIZE = 8  # grids and rebuilt scenarios kept between requests
_LOCK = threading.Lock()

#: Parameters of the built-in scenarios with their defaults, shown as hints on the page.
#: Any keyword the scenario's factory takes is accepted (``make_scenario`` checks them).
PARAMETER_HINTS: dict[str, str] = {
    "paper": "seed=0 model=latent n_uavs=1",
    "paper-dynamic": "seed=0 report_cell=[23,22] trigger=step model=latent n_uavs=1",
    "random-areas": (
        "rows=30 cols=30 k=5 seed=0 grid=square8 model=latent p_max=0.9 "
        "origin=[29,29] target=[0,0] n_uavs=1 walls=false cell_size=1.0 texture=cell"
    ),
    "barrier": "rows=30 cols=30 band_rows=3 p_low=0.05 p_high=0.15 seed=0 grid=square8 n_uavs=3",
    "tiny": "model=latent n_uavs=1",
}


class WebError(ValueError):
    """A request the server refuses; ``status`` is the HTTP status code (4xx)."""

    def __init__(self, message: str, status: int = 400) -> None:
        super().__init__(message)
        self.status = status


def require(obj: object, key: str, where: str = "request") -> Any:
    """``obj[key]`` of a JSON object, or a :class:`WebError` naming the missing key."""
    if not isinstance(obj, dict):
        raise WebError(f"{where} is {type(obj).__name__}, not a JSON object: give {{...}}.")
    if key not in obj:
        raise WebError(f"{where} has no {key!r}: see docs/web.md for the JSON schema.")
    return obj[key]


def check_keys(obj: dict, known: tuple[str, ...], where: str = "") -> None:
    """Refuse a key of the JSON object ``obj`` that the API does not read (a misspelt
    ``n_uav`` would otherwise leave the default in force); ``where`` is the object's key path
    (``"team"``, ``"mission.source"``; ``""`` for the request body itself)."""
    unknown = [key for key in obj if key not in known]
    if unknown:
        names = ", ".join(f"{where}.{key}" if where else str(key) for key in unknown)
        raise WebError(
            f"{names}: unknown key{'s' if len(unknown) > 1 else ''} of "
            f"{where or 'the request'}: its keys are {', '.join(known)}; fix the spelling or "
            "leave it out (docs/web.md)."
        )


#: Keys of a mission object (``p_kill_base`` and ``p_kill_changes`` are expanded to
#: ``p_kill`` before it is parsed, :mod:`uavthreat.web.edits`).
MISSION_KEYS = ("name", "grid", "p_kill", "p_kill_b64", "origin", "target", "model", "source")
#: Keys of a mission's ``source``: a registered scenario with parameters, or a file.
SOURCE_KEYS = ("scenario", "params", "file")
#: Keys of the team settings of ``/api/plan``, ``/api/montecarlo`` and ``/api/export``.
TEAM_KEYS = ("n_uavs", "c", "penalty", "strategy", "k", "r_min")


@dataclass(frozen=True, eq=False)
class Mission(EndpointCells):
    """A validated mission (module docstring): the map and the mission's end points."""

    grid: Grid
    p_kill: NDArray[np.float64]  # (n_cells,) P(S) per cell, Eq. 2
    origin: tuple[int, int]
    target: tuple[int, int]
    model: str
    name: str = "custom"
    source: dict | None = None

    def risk(self, model: str | None = None) -> RiskMap:
        """The :class:`RiskMap` of this P(S) under ``model`` (default the mission's)."""
        return RiskMap.from_kill_probability(self.grid, self.p_kill, model or self.model)


# Grids by spec: a grid caches its neighbour table (34 ms to build at 300x300), and every
# request of an editing session sends the same grid.
_GRIDS: OrderedDict[str, Grid] = OrderedDict()


def _check_grid_spec(spec: object) -> Grid:
    if not isinstance(spec, dict):
        raise WebError(f"mission grid={spec!r} is not an object like {{'kind': 'square', ...}}.")
    for side in ("rows", "cols"):
        if side in spec:
            check_int(
                f"grid {side}",
                spec[side],
                1,
                MAX_SIDE,
                hint=f"give 1..{MAX_SIDE} cells: the page refuses larger maps",
                error=WebError,
            )
    key = json.dumps(spec, sort_keys=True, default=repr)
    with _LOCK:
        grid = _GRIDS.get(key)
    if grid is None:
        try:
            grid = grid_from_spec(spec)
        except GridError as exc:
            raise WebError(str(exc)) from None
    with _LOCK:  # requests run in a thread pool
        _GRIDS[key] = grid
        _GRIDS.move_to_end(key)
        while len(_GRIDS) > _CACHE_SIZE:
            _GRIDS.popitem(last=False)
    return grid


def _check_cell(grid: Grid, name: str, value: object) -> tuple[int, int]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise WebError(f"mission {name}={value!r} is not a [row, col] pair of ints.")
    r = check_int(f"{name} row", value[0], 0, grid.rows - 1, error=WebError)
    c = check_int(f"{name} col", value[1], 0, grid.cols - 1, error=WebError)
    return r, c


def _decode_p_kill(text: object, n_cells: int) -> NDArray[np.float64]:
    """``p_kill_b64``: P(S) as base64 of little-endian float64s (the page's compact form of
    ``p_kill``: the same numbers, bit for bit, at a tenth of the parsing time)."""
    try:
        data = base64.b64decode(text, validate=True) if isinstance(text, str) else None
    except (binascii.Error, ValueError):
        data = None
    if data is None or len(data) != 8 * n_cells:
        raise WebError(
            f"mission p_kill_b64 must be base64 of {n_cells} little-endian float64 P(S) "
            "values (8 bytes each), or send p_kill as a list."
        )
    return np.frombuffer(data, dtype="<f8")


def parse_mission(obj: object) -> Mission:
    """A :class:`Mission` from its JSON form; :class:`WebError` naming the bad field."""
    grid = _check_grid_spec(require(obj, "grid", "mission"))
    check_keys(obj, MISSION_KEYS, "mission")
    if isinstance(obj, dict) and "p_kill_b64" in obj and "p_kill" in obj:
        raise WebError(
            "mission gives both p_kill and p_kill_b64: send the map once, in one of the two."
        )
    if isinstance(obj, dict) and "p_kill_b64" in obj:
        raw = _decode_p_kill(obj["p_kill_b64"], grid.n_cells)
    else:
        raw = require(obj, "p_kill", "mission")  # a JSON list (or the server's own array)
        if not isinstance(raw, (list, np.ndarray)) or len(raw) != grid.n_cells:
            size = len(raw) if isinstance(raw, (list, np.ndarray)) else type(raw).__name__
            raise WebError(
                f"mission p_kill has {size} entries: give a list of {grid.n_cells} P(S) "
                "values, one per cell in row-major order."
            )
    p = check_probabilities("mission p_kill", raw, (grid.n_cells,), error=WebError)
    origin = _check_cell(grid, "origin", require(obj, "origin", "mission"))
    target = _check_cell(grid, "target", require(obj, "target", "mission"))
    if origin == target:
        raise WebError(f"origin and target are the same cell {list(origin)}: move one of them.")
    model = check_choice("mission model", obj.get("model", "latent"), RISK_MODELS, error=WebError)
    name = obj.get("name", "custom")
    if not isinstance(name, str) or len(name) > 200:
        raise WebError(f"mission name={name!r} must be a string of at most 200 characters.")
    source = obj.get("source")
    if source is not None and not isinstance(source, dict):
        raise WebError(f"mission source={source!r} must be null or an object.")
    if source is not None:
        check_keys(source, SOURCE_KEYS, "mission.source")
    p.setflags(write=False)
    return Mission(grid, p, origin, target, model, name or "custom", source)


def _plain(value: float) -> float | int:
    # P(S) values are sent exactly (the page sends them back and must plan on the same map)
    return int(value) if value == 0.0 or value == 1.0 else float(value)


def mission_json(mission: Mission) -> dict[str, Any]:
    """The JSON form of ``mission`` (the inverse of :func:`parse_mission`)."""
    return {
        "name": mission.name,
        "grid": mission.grid.spec(),
        "p_kill": [_plain(x) for x in mission.p_kill.tolist()],
        "origin": list(mission.origin),
        "target": list(mission.target),
        "model": mission.model,
        "source": mission.source,
    }


def mission_from_scenario(sc: Scenario, source: dict | None = None) -> Mission:
    """The mission of a scenario's prior map (its Eq. 2 P(S) and risk model)."""
    _check_size(sc.grid)
    return Mission(
        sc.grid,
        np.asarray(sc.risk.p_kill, dtype=np.float64),
        tuple(sc.origin),
        tuple(sc.target),
        sc.risk.model or "latent",
        sc.name,
        source,
    )


def _check_size(grid: Grid) -> None:
    if grid.rows > MAX_SIDE or grid.cols > MAX_SIDE:
        raise WebError(
            f"the map is {grid.rows}x{grid.cols} cells: the page takes at most "
            f"{MAX_SIDE}x{MAX_SIDE}; use the library or the CLI for larger maps.",
            413,
        )


def check_scenario_team(sc: Scenario, shown_as: str) -> Scenario:
    """``sc`` if its team (a file's header ``n_uavs``) is within :data:`MAX_UAVS`, as an
    explicit ``n_uavs`` must be; else a :class:`WebError` naming the file."""
    check_int(
        f"{shown_as} n_uavs",
        sc.n_uavs,
        1,
        MAX_UAVS,
        hint=f"the page plans at most {MAX_UAVS} UAVs: save the file with a smaller team",
        error=WebError,
    )
    return sc


def check_scenario_params(name: object, params: object) -> tuple[str, dict[str, Any]]:
    """A registered scenario name and its keyword parameters, with the size limits applied."""
    names = scenario_names()
    check_choice("scenario", name, names, error=WebError)
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise WebError(f"params={params!r} must be an object of scenario keyword arguments.")
    for side in ("rows", "cols"):
        if side in params:
            check_int(side, params[side], 1, MAX_SIDE, error=WebError)
    if "k" in params:  # number of random threat areas: each is painted over the whole map
        k = check_int("k", params["k"], 0, 1000, error=WebError)
        _check_area_work(k, params)
    if "n_uavs" in params:
        check_int("n_uavs", params["n_uavs"], 1, MAX_UAVS, error=WebError)
    if "seed" in params:  # the page keeps it in source as a double: above 2**53 it changes
        check_seed(params["seed"])
    return str(name), dict(params)


def _check_area_work(k: int, params: dict[str, Any]) -> None:
    """Refuse ``k`` areas whose painting (k passes over the map's cells) would hold a worker
    for seconds: at most :data:`MAX_AREA_CELLS` area-cells."""
    defaults = inspect.signature(random_areas).parameters
    rows, cols = (params.get(s, defaults[s].default) for s in ("rows", "cols"))
    if type(rows) is not int or type(cols) is not int:
        return  # refused by the factory, which names the parameter
    if k * rows * cols > MAX_AREA_CELLS:
        most = MAX_AREA_CELLS // (rows * cols)
        raise WebError(
            f"k={k} threat areas on a {rows}x{cols} map is {k * rows * cols} area-cells to "
            f"paint: the page paints at most k x rows x cols = {MAX_AREA_CELLS} (k <= {most} "
            "on this map); give a smaller k or map, or use the library or the CLI."
        )


# A few rebuilt scenarios are kept: replay and save need the scenario's events and patrols,
# which the mission JSON does not carry.
_CACHE: OrderedDict[str, Scenario] = OrderedDict()


def scenario_from_source(source: object, root: FilePath) -> Scenario:
    """Rebuild the scenario a mission came from: ``{"scenario": name, "params": {...}}`` or
    ``{"file": "path.npz"}`` (a path inside ``root``)."""
    if not isinstance(source, dict):
        raise WebError(f"source={source!r} must be an object with 'scenario' or 'file'.")
    if "file" in source:
        path = safe_path(root, source["file"], suffix=".npz", must_exist=True)
        key = f"file:{path}:{path.stat().st_mtime_ns}"
        # the grid a file declares is checked before anything is decompressed
        build = lambda: load_scenario(path, max_cells=MAX_SIDE * MAX_SIDE)  # noqa: E731
    else:
        name, params = check_scenario_params(source.get("scenario"), source.get("params"))
        key = f"name:{name}:{sorted(params.items())!r}"
        build = lambda: make_scenario(name, **params)  # noqa: E731
    with _LOCK:
        cached = _CACHE.get(key)
    if cached is not None:
        return cached
    try:
        sc = build()
    except TypeError as exc:  # a parameter of the wrong type reached the factory
        raise WebError(f"scenario parameters are not accepted: {exc}") from None
    _check_size(sc.grid)
    if "file" in source:
        check_scenario_team(sc, f"file {source['file']!r}")
    with _LOCK:
        _CACHE[key] = sc
        _CACHE.move_to_end(key)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return sc


def mission_scenario(mission: Mission, root: FilePath, n_uavs: int | None = None) -> Scenario:
    """A :class:`Scenario` of the mission's (edited) map.

    The scripted events, patrols, threat speed and time limit of the scenario the mission came
    from are kept when its grid is the mission's (an event's map replaces the belief when it
    fires, as in the library). Without a source the time limit is ``n_cells`` steps. A source
    that cannot be rebuilt (an unknown scenario, parameters it refuses, a path outside the
    directory, a file that is gone) is refused with its own status: a replay without the
    scenario's events would answer for another mission.
    """
    base = None
    if mission.source:
        try:
            base = scenario_from_source(mission.source, root)
        except OSError as exc:  # removed or unreadable since it was checked
            raise WebError(
                f"source {mission.source!r} cannot be read ({exc.strerror or exc}): send the "
                "mission without source to fly its map alone.",
                404,
            ) from None
    if base is not None and base.grid != mission.grid:
        base = None
    m = base.n_uavs if base is not None and n_uavs is None else (n_uavs or 1)
    kw: dict[str, Any] = {"time_limit": mission.grid.n_cells}
    if base is not None:
        kw = {
            "time_limit": base.time_limit,
            "events": base.events,
            "threat_speed": base.threat_speed,
            "patrols": base.patrols,
        }
    return Scenario(
        mission.grid,
        mission.risk(),
        mission.origin,
        mission.target,
        n_uavs=m,
        name=mission.name,
        **kw,
    )


def safe_path(
    root: FilePath, value: object, *, suffix: str | None = None, must_exist: bool = False
) -> FilePath:
    """``value`` as a path inside ``root`` (the directory the server was started in).

    Refuses ``..`` components, absolute paths outside ``root`` and symlinks leading out of it
    (the path is resolved before the check), with a 403 :class:`WebError`.
    """
    if not isinstance(value, str) or not value.strip():
        raise WebError(f"path={value!r} must be a non-empty string, e.g. 'maps/mission.npz'.")
    if "\x00" in value or len(value) > 1000:
        raise WebError("path has a NUL byte or is longer than 1000 characters.")
    raw = FilePath(value)
    if ".." in raw.parts:
        raise WebError(
            f"path {value!r} contains '..': give a path inside the server's directory.", 403
        )
    resolved = (raw if raw.is_absolute() else root / raw).resolve()
    if not resolved.is_relative_to(root):
        raise WebError(
            f"path {value!r} leads outside the server's directory {os.fspath(root)!r} "
            "(absolute path or symlink): give a path inside it.",
            403,
        )
    if suffix is not None and resolved.suffix != suffix:
        raise WebError(f"path {value!r} must end in {suffix!r}.")
    if must_exist and not resolved.is_file():
        raise WebError(f"path {value!r} is not a file in the server's directory.", 404)
    return resolved


def check_seed(value: object) -> int:
    """A request's ``seed``: an int in ``[0, MAX_SEED]``."""
    return check_int(
        "seed",
        value,
        0,
        MAX_SEED,
        hint="give a non-negative int below 2**53 (the page's numbers are doubles)",
        error=WebError,
    )


def check_team(obj: object) -> dict[str, Any]:
    """The team settings of a request (``n_uavs``, ``c``, ``penalty``, ``strategy``, ``k``,
    ``r_min``), with their defaults."""
    if obj is None:
        obj = {}
    if not isinstance(obj, dict):
        raise WebError(f"team={obj!r} must be an object (see docs/web.md).")
    check_keys(obj, TEAM_KEYS, "team")
    m = check_int("n_uavs", obj.get("n_uavs", 1), 1, MAX_UAVS, error=WebError)
    c = check_real("c", obj.get("c", 0.0), 0.0, 100.0, error=WebError)
    penalty = obj.get("penalty", 1.0)
    if penalty is not None:
        penalty = check_real("penalty", penalty, 0.0, 1e6, error=WebError)
    k = check_int("k", obj.get("k", 1), 1, m, hint=f"give 1..n_uavs={m}", error=WebError)
    r_min = obj.get("r_min")
    if r_min is not None:
        r_min = check_real("r_min", r_min, 0.0, 1e6, error=WebError)
        if r_min == 0.0 or not math.isfinite(r_min):
            r_min = None  # 0 means: no refinement
    return {
        "n_uavs": m,
        "c": c,
        "penalty": penalty,
        "strategy": obj.get("strategy", "sequential-penalty"),
        "k": k,
        "r_min": r_min,
    }
