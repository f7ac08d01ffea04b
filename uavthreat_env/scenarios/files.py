"""Named mission scenarios, their registry, and the scenario file format (paper §8).

Scenarios
---------
``paper``         :func:`paper_section8`, the 30x30 map of §8 (Figures 6.5, 6.6, 6.9).
``random-areas``  :func:`random_areas`, k random threat areas on any grid kind and size.
``tiny``          :func:`tiny`, a 5x7 map with a risky direct route and a zero-risk detour.

Later issues register more (``barrier``, ``paper-dynamic``) with one
:func:`register_scenario` call each. :func:`make_scenario` builds a scenario by name, or
loads it when given the path of a ``.npz`` scenario file.

File format (``uavthreat-scenario``, version 1)
-----------------------------------------------
One ``.npz`` archive (:func:`numpy.savez_compressed`, readable with
``numpy.load(path, allow_pickle=False)``) holding:

``header``
    A 0-d unicode array: a JSON object with the keys

    ``format`` (``"uavthreat-scenario"``), ``version`` (``1``), ``name``,
    ``grid`` (:meth:`Grid.spec`, rebuilt by :func:`uavthreat_env.grid.grid_from_spec`),
    ``origin`` and ``target`` (``[row, col]``, 0-based), ``n_uavs``, ``time_limit``
    (int or null), ``threat_speed``, ``patrols`` (list of lists of flat cell ids),
    ``events`` (list of ``{"step": int|null, "uav": int, "cell": int|null, "risk": k}``,
    where ``k`` indexes the map arrays) and ``n_maps`` (number of risk maps stored).
``risk{k}_p_occupied``, ``risk{k}_p_detect_given_threat``, ``risk{k}_p_detect_given_clear``, ``risk{k}_p_kill_given_detect``
    The four per-cell probability arrays of :class:`RiskMap` ``k``, float64 of shape
    ``(n_cells,)``. Map 0 is the scenario's prior map; maps 1.. belong to the events.

:func:`save_scenario` writes to a temporary file in the destination directory and renames
it into place (``os.replace``), so the file is either complete or absent.
:func:`load_scenario` validates everything and raises :class:`ScenarioFileError` (a
``ValueError``) naming the file and the problem.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .atomic import atomic_write
from .grid import Grid, GridError, HexGrid, SquareGrid, grid_from_spec
from .risk import RISK_MODELS, RiskMap, RiskMapError
from .scenario import MapEvent, Scenario, ScenarioError

__all__ = [
    "ThreatArea",
    "paint_areas",
    "paper_section8",
    "random_areas",
    "tiny",
    "register_scenario",
    "make_scenario",
    "scenario_names",
    "save_scenario",
    "load_scenario",
    "ScenarioFileError",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "GRID_KINDS",
]

FORMAT_NAME = "uavthreat-scenario"
FORMAT_VERSION = 1
GRID_KINDS = ("square8", "square4", "hex")
_RISK_FIELDS = (
    "p_occupied",
    "p_detect_given_threat",
    "p_detect_given_clear",
    "p_kill_given_detect",
)


class ScenarioFileError(ScenarioError):
    """A scenario file that cannot be read: missing, corrupt, of another version or inconsistent."""


# ----------------------------------------------------------------------------- threat areas
@dataclass(frozen=True)
class ThreatArea:
    """An elliptic or rectangular area whose cells get P(S_i) uniform in ``[p_low, p_high)`` (§8).

    Attributes
    ----------
    center : (float, float)
        Centre ``(x, y)`` [m], in the frame of :attr:`Grid.centers`.
    radii : (float, float)
        Semi-axes [m] before rotation (along x, along y).
    angle : float
        Rotation of the ellipse [rad], counter-clockwise.
    p_low, p_high : float
        Range of the uniform P(S_i) of the area's cells, ``0 <= p_low <= p_high <= 1``.
    shape : {"ellipse", "rectangle"}
        A rectangle has blunt ends: the tapered tips of a long thin ellipse leave diagonal
        gaps that an 8-connected path slips through between two threat cells.
    """

    center: tuple[float, float]
    radii: tuple[float, float]
    angle: float = 0.0
    p_low: float = 0.0
    p_high: float = 1.0
    shape: str = "ellipse"

    def contains(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each point ``(x, y)`` [m] lies in the ellipse."""
        d = np.asarray(points, dtype=np.float64) - np.asarray(self.center, dtype=np.float64)
        cos, sin = math.cos(self.angle), math.sin(self.angle)
        u = d[:, 0] * cos + d[:, 1] * sin  # coordinates in the ellipse's own axes
        v = -d[:, 0] * sin + d[:, 1] * cos
        a, b = self.radii
        if self.shape == "rectangle":
            return (np.abs(u) <= a) & (np.abs(v) <= b)
        return (u / a) ** 2 + (v / b) ** 2 <= 1.0


def paint_areas(
    grid: Grid, areas: list[ThreatArea] | tuple[ThreatArea, ...], rng: np.random.Generator
) -> NDArray[np.float64]:
    """Flat P(S_i) of ``grid`` from threat areas: uniform random inside each area, zero elsewhere.

    A cell belongs to an area when its centre does. Where areas overlap, the larger value
    holds, so every P(S_i) stays within its areas' ranges; a draw never reaches 1 unless the
    area asks for it (``p_low == p_high == 1``, an impassable wall), so maps of areas with
    ``p_high <= 1`` always leave a path. Draws come from ``rng`` in the order of ``areas``
    and then of the flat cell ids, so a seed fixes the map.
    """
    p = np.zeros(grid.n_cells)
    centers = grid.centers
    below_one = np.nextafter(1.0, 0.0)
    for k, area in enumerate(areas):
        if not 0.0 <= area.p_low <= area.p_high <= 1.0:
            raise ScenarioError(
                f"areas[{k}] has p_low={area.p_low!r}, p_high={area.p_high!r}: "
                "give 0 <= p_low <= p_high <= 1."
            )
        if area.shape not in ("ellipse", "rectangle"):
            raise ScenarioError(
                f"areas[{k}] has shape={area.shape!r}: use 'ellipse' or 'rectangle'."
            )
        if min(area.radii) <= 0.0:
            raise ScenarioError(f"areas[{k}] has radii={area.radii!r}: give semi-axes > 0 [m].")
        inside = area.contains(centers)
        if area.p_low == area.p_high:
            draw = np.full(int(inside.sum()), float(area.p_low))
        else:
            # uniform(a, b) may round up to b; keep P(S) < 1 so no accidental wall appears.
            draw = np.minimum(
                rng.uniform(area.p_low, area.p_high, size=int(inside.sum())), below_one
            )
        p[inside] = np.maximum(p[inside], draw)
    return p


def _check_model(model: object) -> str:
    if model not in RISK_MODELS:
        raise ScenarioError(f"model={model!r} is unknown: use one of {RISK_MODELS}.")
    return str(model)


def _rng(seed: object) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise ScenarioError(f"seed={seed!r} must be an int >= 0 or a numpy.random.Generator.")
    return np.random.default_rng(int(seed))


# ------------------------------------------------------------------------- the §8 scenario
# Five areas between the origin (row 29, col 29) and the target (row 2, col 4). A long
# low-risk band (area 0, a rotated rectangle) lies across the direct route with zero-risk gaps
# at both ends; area 1 sits beside the target, area 2 beside the origin, areas 3 and 4 on the
# two flanks. The safest route (c = 0, Eq. 6) goes round the end of the band (~47 moves, zero
# risk); with c = 0.1 (Eq. 7) crossing the band (2-3 cells of P(S) < 0.3, ~0.3 of weight) is
# cheaper than the ~15 extra moves (1.5) of the detour, as in Figures 6.5 and 6.6.
# Coordinates are (x, y) = (col + 0.5, row + 0.5) [m] on the unit-cell grid.
_PAPER_AREAS = (
    ThreatArea((15.5, 15.5), (15.0, 1.8), -math.pi / 4, 0.02, 0.3, shape="rectangle"),
    ThreatArea((9.0, 7.0), (3.2, 2.2), math.pi / 6, 0.2, 0.8),
    ThreatArea((24.0, 23.5), (2.5, 2.5), 0.0, 0.1, 0.6),
    ThreatArea((4.0, 17.0), (3.0, 2.0), math.pi / 3, 0.3, 0.9),
    ThreatArea((16.0, 26.0), (3.5, 2.0), -math.pi / 8, 0.3, 0.9),
)


def paper_section8(seed: int = 0, model: str = "latent", n_uavs: int = 1) -> Scenario:
    """The map of §8 (Figures 6.5, 6.6 and 6.9): 30x30 square cells with oblique moves.

    "We generated random numbers with a uniform distribution in certain areas (5 areas in
    this simulation) and assigned them to P(S_i)": five elliptic areas with uniform random
    P(S_i) (each in its own range), zero elsewhere. The origin is the paper's cell (30, 30)
    and the target its cell (3, 5), 1-based, i.e. ``(29, 29)`` and ``(2, 4)`` here; both carry
    zero risk. The areas are placed so that, as in the paper, the c = 0 path (Eq. 6) takes a
    non-direct zero-risk detour while the c = 0.1 path (Eq. 7) is shorter but crosses cells
    of non-zero P(S).

    Parameters
    ----------
    seed : int or numpy.random.Generator
        Seed of the uniform draws (the areas' shapes are fixed).
    model : {"latent", "independent"}
        Risk model of :meth:`RiskMap.from_kill_probability`.
    n_uavs : int
        Default team size (3 for Figure 6.9).
    """
    grid = SquareGrid(30, 30, connectivity=8)
    p = paint_areas(grid, _PAPER_AREAS, _rng(seed))
    origin, target = (29, 29), (2, 4)
    p[[grid.index(*origin), grid.index(*target)]] = 0.0
    risk = RiskMap.from_kill_probability(grid, p, _check_model(model))
    return Scenario(
        grid, risk, origin, target, n_uavs=n_uavs, time_limit=grid.n_cells, name="paper"
    )


# ----------------------------------------------------------------------- random areas
def _make_grid(kind: object, rows: int, cols: int, cell_size: float) -> Grid:
    if kind == "square8":
        return SquareGrid(rows, cols, connectivity=8, cell_size=cell_size)
    if kind == "square4":
        return SquareGrid(rows, cols, connectivity=4, cell_size=cell_size)
    if kind == "hex":
        return HexGrid(rows, cols, cell_size=cell_size)
    raise ScenarioError(f"grid={kind!r} is unknown: use one of {GRID_KINDS}.")


def random_areas(
    rows: int = 30,
    cols: int = 30,
    k: int = 5,
    seed: int = 0,
    grid: str = "square8",
    model: str = "latent",
    p_max: float = 0.9,
    origin: tuple[int, int] | None = None,
    target: tuple[int, int] | None = None,
    n_uavs: int = 1,
    walls: bool = False,
    cell_size: float = 1.0,
    texture: str = "cell",
) -> Scenario:
    """A seeded map of ``k`` random elliptic threat areas in the manner of §8, on any grid.

    Each area has a uniform random centre in the region, semi-axes between 5% and 20% of the
    region's smaller side and a random orientation; its cells get P(S_i) uniform in
    ``[0, p_max)``, so with ``p_max <= 1`` no cell has P(S) = 1 and every target is
    reachable. ``walls=True`` instead sets P(S) = 1 in the areas (impassable obstacles); then a
    path may not exist.

    Parameters
    ----------
    rows, cols : int
        Grid shape [cells].
    k : int
        Number of threat areas (>= 0).
    seed : int or numpy.random.Generator
    grid : {"square8", "square4", "hex"}
    model : {"latent", "independent"}
    p_max : float
        Upper end of the uniform P(S_i), in (0, 1].
    origin, target : (row, col), optional
        Default: the last cell ``(rows-1, cols-1)`` and the first cell ``(0, 0)``. Both are
        given zero risk.
    n_uavs : int
    walls : bool
    cell_size : float
        [m]
    texture : {"cell", "area"}
        ``"cell"``: every cell of an area draws its own uniform P(S_i) (a rough map, whose
        least-cost routes zigzag between cells); ``"area"``: one uniform draw per area,
        shared by its cells (smooth areas of constant risk).
    """
    g = _make_grid(grid, rows, cols, cell_size)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ScenarioError(f"k={k!r} must be an int >= 0 (the number of threat areas).")
    try:
        p_max = float(p_max)
    except (TypeError, ValueError):
        raise ScenarioError(
            f"p_max={p_max!r} is not a number: give a probability in (0, 1]."
        ) from None
    if not 0.0 < p_max <= 1.0:
        raise ScenarioError(
            f"p_max={p_max!r} must lie in (0, 1]; use walls=True for impassable areas."
        )
    if texture not in ("cell", "area"):
        raise ScenarioError(f"texture={texture!r} is unknown: use 'cell' or 'area'.")
    rng = _rng(seed)
    xmin, xmax, ymin, ymax = g.extent
    side = min(xmax - xmin, ymax - ymin)
    areas = []
    for _ in range(int(k)):
        cx, cy = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        a, b = rng.uniform(0.05 * side, 0.2 * side, size=2)
        angle = rng.uniform(0.0, math.pi)
        lo, hi = (1.0, 1.0) if walls else (0.0, p_max)
        if texture == "area" and not walls:
            lo = hi = float(min(rng.uniform(0.0, p_max), np.nextafter(1.0, 0.0)))
        areas.append(
            ThreatArea(
                (cx, cy), (max(a, 0.5 * g.cell_size), max(b, 0.5 * g.cell_size)), angle, lo, hi
            )
        )
    p = paint_areas(g, areas, rng)
    origin = (g.rows - 1, g.cols - 1) if origin is None else tuple(origin)
    target = (0, 0) if target is None else tuple(target)
    o, t = g.cell_of("origin", origin), g.cell_of("target", target)
    p[[o, t]] = 0.0
    risk = RiskMap.from_kill_probability(g, p, _check_model(model))
    return Scenario(
        g, risk, origin, target, n_uavs=n_uavs, time_limit=g.n_cells, name="random-areas"
    )


# ------------------------------------------------------------------------------- tiny
def tiny(model: str = "latent", n_uavs: int = 1) -> Scenario:
    """A 5x7 square-8 map with a risky direct route and a longer zero-risk detour.

    ::

        row 0   O . H H H . T        O origin (0, 0), T target (0, 6)
        row 1   . . H X H . .        H: P(S) = 0.6, X: P(S) = 0.9
        row 2   . . H X H . .
        row 3   . . H H H . .
        row 4   . . . . . . .        the safe detour runs along row 4

    The direct route (6 moves) crosses three threat cells; the detour (10 moves) has zero
    risk, so both Eq. 6 and Eq. 7 with c < 0.5 choose the detour.
    """
    grid = SquareGrid(5, 7, connectivity=8)
    p = np.zeros((5, 7))
    p[0:4, 2:5] = 0.6
    p[1:3, 3] = 0.9
    risk = RiskMap.from_kill_probability(grid, p, _check_model(model))
    return Scenario(grid, risk, (0, 0), (0, 6), n_uavs=n_uavs, time_limit=grid.n_cells, name="tiny")


# --------------------------------------------------------------------------- registry
_REGISTRY: dict[str, Callable[..., Scenario]] = {}


def register_scenario(
    name: str, factory: Callable[..., Scenario], *, overwrite: bool = False
) -> None:
    """Register ``factory(**kwargs) -> Scenario`` under ``name`` for :func:`make_scenario`."""
    if not isinstance(name, str) or not name or name.endswith(".npz"):
        raise ScenarioError(f"name={name!r} must be a non-empty string not ending in '.npz'.")
    if not callable(factory):
        raise ScenarioError(
            f"factory={factory!r} is not callable: give a function returning a Scenario."
        )
    if name in _REGISTRY and not overwrite:
        raise ScenarioError(
            f"scenario {name!r} is already registered: pass overwrite=True to replace it."
        )
    _REGISTRY[name] = factory


def scenario_names() -> list[str]:
    """Names known to :func:`make_scenario`, sorted."""
    return sorted(_REGISTRY)


def make_scenario(name: str, **kwargs) -> Scenario:
    """Build the registered scenario ``name`` with ``kwargs``, or load a ``.npz`` scenario file.

    Raises :class:`ScenarioError` for an unknown name (listing the known ones) or keyword
    arguments the factory does not take, :class:`ScenarioFileError` for a bad file.

    Examples
    --------
    >>> make_scenario("tiny").grid
    SquareGrid(rows=5, cols=7, connectivity=8, cell_size=1.0)
    """
    if isinstance(name, os.PathLike) or (isinstance(name, str) and name.endswith(".npz")):
        if kwargs:
            raise ScenarioError(
                f"scenario file {os.fspath(name)!r} takes no parameters, got {sorted(kwargs)}: "
                "parameters apply to named scenarios only."
            )
        return load_scenario(name)
    if name not in _REGISTRY:
        raise ScenarioError(
            f"scenario {name!r} is unknown: use one of {scenario_names()} or the path of a .npz scenario file."
        )
    factory = _REGISTRY[name]
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # builtins without a signature: let the call decide
        sig = None
    if sig is not None:
        params = sig.parameters
        takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
        unknown = sorted(set(kwargs) - set(params))
        if unknown and not takes_any:
            raise ScenarioError(
                f"scenario {name!r} takes no parameter(s) {unknown}: it accepts {sorted(params) or 'none'}."
            )
    scenario = factory(**kwargs)
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"the factory of scenario {name!r} returned {type(scenario).__name__}, not a Scenario."
        )
    return scenario


for _name, _factory in {
    "paper": paper_section8,
    "random-areas": random_areas,
    "tiny": tiny,
}.items():
    register_scenario(_name, _factory)


# ------------------------------------------------------------------------- file format
def _risk_arrays(k: int, risk: RiskMap) -> dict[str, NDArray[np.float64]]:
    return {f"risk{k}_{f}": np.asarray(getattr(risk, f), dtype=np.float64) for f in _RISK_FIELDS}


def save_scenario(scenario: Scenario, path: str | os.PathLike) -> None:
    """Write ``scenario`` to ``path`` in the ``uavthreat-scenario`` v1 format (module docstring).

    The file is written exactly at ``path`` (no suffix is added; ``.npz`` is customary) via a
    temporary file and ``os.replace``, so it is complete or absent.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario={scenario!r} is not a Scenario.")
    maps = [scenario.risk] + [ev.risk for ev in scenario.events]
    header = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "name": scenario.name,
        "grid": scenario.grid.spec(),
        "origin": list(scenario.origin),
        "target": list(scenario.target),
        "n_uavs": int(scenario.n_uavs),
        "time_limit": None if scenario.time_limit is None else int(scenario.time_limit),
        "threat_speed": float(scenario.threat_speed),
        "patrols": [list(route) for route in scenario.patrols],
        "events": [
            {
                "step": None if ev.step is None else int(ev.step),
                "uav": int(ev.uav),
                "cell": None if ev.cell is None else int(ev.cell),
                "risk": k + 1,
            }
            for k, ev in enumerate(scenario.events)
        ],
        "n_maps": len(maps),
    }
    arrays: dict[str, NDArray] = {"header": np.array(json.dumps(header))}
    for k, risk in enumerate(maps):
        arrays.update(_risk_arrays(k, risk))
    with atomic_write(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)


_HEADER_KEYS = (
    "format",
    "version",
    "name",
    "grid",
    "origin",
    "target",
    "n_uavs",
    "time_limit",
    "threat_speed",
    "patrols",
    "events",
    "n_maps",
)


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read a scenario written by :func:`save_scenario`, validating it.

    Raises
    ------
    ScenarioFileError
        The file is missing, not an npz archive, corrupt, of another format or version, lacks
        keys or arrays, or holds arrays of the wrong shape, invalid probabilities or an
        inconsistent scenario. The message names the file and the problem.
    """
    where = os.fspath(path)

    def fail(problem: str) -> ScenarioFileError:
        return ScenarioFileError(f"scenario file {where!r}: {problem}")

    if not os.path.isfile(where):
        raise fail("no such file; give the path of a .npz file written by save_scenario.")
    try:
        with np.load(where, allow_pickle=False) as npz:
            names = set(npz.files)
            if "header" not in names:
                raise fail("has no 'header' entry: it is not a uavthreat scenario file.")
            header_text = npz["header"]
            ok = (
                isinstance(header_text, np.ndarray)
                and header_text.shape == ()
                and header_text.dtype.kind == "U"
            )
            header_text = str(header_text.item()) if ok else None
            if header_text is None:
                raise fail("its 'header' is not a single JSON string.")
            header = _parse_header(header_text, fail)
            n_maps = header["n_maps"]
            data = {}
            for k in range(n_maps):
                for f in _RISK_FIELDS:
                    key = f"risk{k}_{f}"
                    if key not in names:
                        raise fail(f"array {key!r} is missing ({n_maps} maps are declared).")
                    data[key] = npz[key]
    except ScenarioFileError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise fail(f"is corrupt or not an npz archive ({type(exc).__name__}: {exc}).") from None
    return _build_scenario(header, data, fail)


def _parse_header(text: str, fail: Callable[[str], ScenarioFileError]) -> dict:
    try:
        header = json.loads(text)
    except json.JSONDecodeError as exc:
        raise fail(f"its header is not valid JSON ({exc}).") from None
    if not isinstance(header, dict):
        raise fail("its header is not a JSON object.")
    if header.get("format") != FORMAT_NAME:
        raise fail(f"format is {header.get('format')!r}, expected {FORMAT_NAME!r}.")
    if header.get("version") != FORMAT_VERSION:
        raise fail(
            f"format version {header.get('version')!r} is not supported: this uavthreat reads "
            f"version {FORMAT_VERSION}; re-save the scenario with a matching version."
        )
    missing = [k for k in _HEADER_KEYS if k not in header]
    if missing:
        raise fail(f"header lacks the key(s) {missing}.")
    n_maps = header["n_maps"]
    if isinstance(n_maps, bool) or not isinstance(n_maps, int) or n_maps < 1:
        raise fail(f"n_maps={n_maps!r} must be an int >= 1.")
    if not isinstance(header["events"], list) or not isinstance(header["patrols"], list):
        raise fail("header 'events' and 'patrols' must be lists.")
    return header


def _build_scenario(header: dict, data: dict, fail: Callable[[str], ScenarioFileError]) -> Scenario:
    try:
        grid = grid_from_spec(header["grid"])
    except GridError as exc:
        raise fail(f"bad grid spec: {exc}") from None
    maps = []
    for k in range(header["n_maps"]):
        fields = {}
        for f in _RISK_FIELDS:
            key = f"risk{k}_{f}"
            arr = data[key]
            if not isinstance(arr, np.ndarray):  # np.load hands back non-.npy members as bytes
                raise fail(f"entry {key!r} is corrupt: it is not a .npy array.")
            if arr.shape != (grid.n_cells,):
                raise fail(
                    f"array {key!r} has shape {arr.shape}, expected ({grid.n_cells},) for the {grid!r}."
                )
            if not np.issubdtype(arr.dtype, np.floating):
                raise fail(f"array {key!r} has dtype {arr.dtype}, expected float64 probabilities.")
            fields[f] = arr
        try:
            maps.append(RiskMap(grid, **fields))
        except RiskMapError as exc:
            raise fail(f"map {k} has invalid probabilities: {exc}") from None
    try:
        events = []
        for j, ev in enumerate(header["events"]):
            if not isinstance(ev, dict) or not {"step", "uav", "cell", "risk"} <= set(ev):
                raise fail(f"events[{j}]={ev!r} needs the keys step, uav, cell, risk.")
            k = ev["risk"]
            if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < len(maps):
                raise fail(
                    f"events[{j}] refers to map {k!r}; the file holds maps 0..{len(maps) - 1}."
                )
            events.append(MapEvent(maps[k], step=ev["step"], uav=ev["uav"], cell=ev["cell"]))
        return Scenario(
            grid,
            maps[0],
            _pair(header["origin"], "origin", fail),
            _pair(header["target"], "target", fail),
            n_uavs=header["n_uavs"],
            time_limit=header["time_limit"],
            name=str(header["name"]),
            events=tuple(events),
            threat_speed=header["threat_speed"],
            patrols=tuple(tuple(_int_list(r, "patrols", fail)) for r in header["patrols"]),
        )
    except ScenarioFileError:
        raise
    except (ValueError, TypeError) as exc:
        raise fail(f"inconsistent scenario: {exc}") from None


def _pair(value: object, name: str, fail: Callable[[str], ScenarioFileError]) -> tuple[int, int]:
    if not isinstance(value, list) or len(value) != 2:
        raise fail(f"{name}={value!r} must be a [row, col] pair.")
    return tuple(_int_list(value, name, fail))  # type: ignore[return-value]


def _int_list(value: object, name: str, fail: Callable[[str], ScenarioFileError]) -> list[int]:
    if not isinstance(value, list) or not all(
        isinstance(v, int) and not isinstance(v, bool) for v in value
    ):
        raise fail(f"{name} entry {value!r} must be a list of ints.")
    return list(value)


# Scenarios of later issues register themselves on import (issue 4: "barrier", issue 5:
# "paper-dynamic").
from . import scenarios_dynamic, scenarios_extra  # noqa: E402, F401
