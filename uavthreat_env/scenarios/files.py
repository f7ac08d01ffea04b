"""The scenario file format: :func:`save_scenario` and :func:`load_scenario` (paper §8 maps on disk).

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

import json
import os
import zipfile
import zlib
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..atomic import atomic_write
from ..grid import GridError, grid_from_spec
from ..risk import RiskMap, RiskMapError
from ..scenario import MapEvent, Scenario, ScenarioError
from ..validation import is_int

__all__ = [
    "save_scenario",
    "load_scenario",
    "ScenarioFileError",
    "FORMAT_NAME",
    "FORMAT_VERSION",
]

FORMAT_NAME = "uavthreat-scenario"
FORMAT_VERSION = 1
_RISK_FIELDS = (
    "p_occupied",
    "p_detect_given_threat",
    "p_detect_given_clear",
    "p_kill_given_detect",
)


class ScenarioFileError(ScenarioError):
    """A scenario file that cannot be read: missing, corrupt, of another version or inconsistent."""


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
    if not is_int(n_maps) or n_maps < 1:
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
            if not is_int(k) or not 0 <= k < len(maps):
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
    if not isinstance(value, list) or not all(is_int(v) for v in value):
        raise fail(f"{name} entry {value!r} must be a list of ints.")
    return list(value)
