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
    where ``k`` indexes the map arrays) and ``n_maps`` (number of risk maps stored); and,
    only for a :class:`~uavthreat_env.scenarios.closed_loop_mission.ClosedLoopScenario`, the optional
    ``closed_loop`` (``{"launch_interval": int, "loss_evidence": bool}``), loaded back as one.
``risk{k}_p_occupied``, ``risk{k}_p_detect_given_threat``, ``risk{k}_p_detect_given_clear``, ``risk{k}_p_kill_given_detect``
    The four per-cell probability arrays of :class:`RiskMap` ``k``, float64 of shape
    ``(n_cells,)``. Map 0 is the scenario's prior map; maps 1.. belong to the events.

:func:`save_scenario` writes to a temporary file in the destination directory and renames
it into place (``os.replace``), so the file is either complete or absent.
:func:`load_scenario` validates everything and raises :class:`ScenarioFileError` (a
``ValueError``) naming the file, the member and the problem. It checks each member's declared
sizes and ``.npy`` header against the grid the file declares before it decompresses anything,
so a forged or hostile file costs bounded memory and time; pickles are never loaded.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import IO

import numpy as np
from numpy.typing import NDArray

from ..atomic import atomic_write
from ..grid import Grid, GridError, grid_from_spec
from ..risk import RiskMap, RiskMapError
from ..scenario import MapEvent, Scenario, ScenarioError
from ..validation import check_int, check_path, is_int
from .closed_loop_mission import ClosedLoopScenario

__all__ = [
    "save_scenario",
    "load_scenario",
    "ScenarioFileError",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MAX_FILE_CELLS",
    "MAX_HEADER_BYTES",
    "MAX_COMPRESSION_RATIO",
]

FORMAT_NAME = "uavthreat-scenario"
FORMAT_VERSION = 1
_RISK_FIELDS = (
    "p_occupied",
    "p_detect_given_threat",
    "p_detect_given_clear",
    "p_kill_given_detect",
)


# Limits of the loader: a file is checked against them before anything is decompressed.
MAX_FILE_CELLS = 1 << 24  # cells of the largest grid a file may declare (4096 x 4096)
MAX_HEADER_BYTES = 1 << 24  # uncompressed size of the 'header' member [bytes]
# Deflate cannot compress better than about 1032:1, so a member claiming more is forged.
MAX_COMPRESSION_RATIO = 1100
#: General-purpose flag bits numpy never sets: encrypted (0), patched data (5), strong encryption (6).
_UNSUPPORTED_FLAGS = 0x1 | 0x20 | 0x40
_NPY_HEADER_MAX = 1 << 16  # bytes of a .npy header (magic, length, dict) we accept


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
    path = check_path("path", path, error=ScenarioError)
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
    if isinstance(scenario, ClosedLoopScenario):
        header["closed_loop"] = {
            "launch_interval": int(scenario.launch_interval),
            "loss_evidence": bool(scenario.loss_evidence),
        }
    arrays: dict[str, NDArray] = {"header": np.array(json.dumps(header))}
    for k, risk in enumerate(maps):
        arrays.update(_risk_arrays(k, risk))
    with atomic_write(path, "wb", error=ScenarioError) as fh:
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
#: Header keys that only some scenarios carry.
_OPTIONAL_HEADER_KEYS = ("closed_loop",)


def short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def load_scenario(path: str | os.PathLike, *, max_cells: int = MAX_FILE_CELLS) -> Scenario:
    """Read a scenario written by :func:`save_scenario`, validating it in bounded memory and time.

    Nothing is decompressed or allocated before it is checked: the archive's member list, then
    the JSON header (at most :data:`MAX_HEADER_BYTES`), then the grid it declares (at most
    ``max_cells`` cells), then each array member's ``.npy`` header (dtype, shape) and its
    compressed and uncompressed sizes against that grid (and the compression ratio against
    :data:`MAX_COMPRESSION_RATIO`); only then are exactly the declared bytes read. Pickles are
    never loaded.

    Parameters
    ----------
    path : str or PathLike
    max_cells : int
        Largest grid (rows x cols) accepted from a file; the arrays of a map of ``n`` cells take
        ``32 n`` bytes. Default :data:`MAX_FILE_CELLS` (a 4096 x 4096 grid).

    Raises
    ------
    ScenarioFileError
        The file is missing, not a zip archive, corrupt or truncated, of another format or
        version, lacks or has extra members or keys, holds arrays of the wrong dtype, shape or
        size, invalid probabilities or an inconsistent scenario. The message names the file,
        the member or key, and the problem.
    """
    where = check_path("path", path, error=ScenarioFileError)

    def fail(problem: str) -> ScenarioFileError:
        return ScenarioFileError(f"scenario file {where!r}: {problem}")

    max_cells = check_int(
        "max_cells", max_cells, lo=2, hint="give the largest grid to accept", error=ScenarioError
    )
    if not os.path.isfile(where):
        raise fail("no such file; give the path of a .npz file written by save_scenario.")
    try:
        with zipfile.ZipFile(where) as zf:
            members = _member_table(zf, fail)
            header = _parse_header(_read_header_text(zf, members, fail), fail)
            grid = _declared_grid(header, max_cells, fail)
            expected = _expected_keys(header["n_maps"], members, fail)
            data = {key: _read_array(zf, members[key], key, grid, fail) for key in expected}
    except ScenarioFileError:
        raise
    except (
        OSError,
        ValueError,
        EOFError,
        KeyError,
        zipfile.BadZipFile,
        zlib.error,
        NotImplementedError,
        RuntimeError,  # zipfile: unknown version, encryption flags
    ) as exc:
        raise fail(f"is corrupt or not an npz archive ({type(exc).__name__}: {exc}).") from None
    return _build_scenario(header, grid, data, fail)


def _member_table(
    zf: zipfile.ZipFile, fail: Callable[[str], ScenarioFileError]
) -> dict[str, zipfile.ZipInfo]:
    """``{key: ZipInfo}`` of the archive's ``<key>.npy`` members, after cheap checks of each."""
    table: dict[str, zipfile.ZipInfo] = {}
    for info in zf.infolist():
        name = info.filename
        if not name.endswith(".npy") or info.is_dir():
            raise fail(
                f"member {name!r} is not a .npy array: a scenario file holds only .npy members."
            )
        key = name[: -len(".npy")]
        if key in table:
            raise fail(f"member {name!r} appears twice.")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise fail(
                f"member {name!r} uses compression method {info.compress_type}: only stored and "
                "deflated members (numpy.savez / savez_compressed) are read."
            )
        if info.flag_bits & _UNSUPPORTED_FLAGS:
            raise fail(
                f"member {name!r} has general-purpose flags {info.flag_bits:#06x} (encrypted or "
                "patched data), which numpy never writes: the file is corrupt or forged."
            )
        if info.file_size > MAX_COMPRESSION_RATIO * max(info.compress_size, 1):
            raise fail(
                f"member {name!r} declares {info.file_size} bytes from {info.compress_size} "
                f"compressed, a ratio above {MAX_COMPRESSION_RATIO}: it is not a deflate stream "
                "numpy wrote (a decompression bomb?)."
            )
        table[key] = info
    if "header" not in table:
        raise fail("has no 'header' entry: it is not a uavthreat scenario file.")
    return table


@contextmanager
def _open_member(
    zf: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, fail: Callable[[str], ScenarioFileError]
) -> Iterator[IO[bytes]]:
    """Open a member; a read error inside the block (bad deflate data, CRC, EOF) names it."""
    try:
        with zf.open(info) as fh:
            yield fh
    except ScenarioFileError:
        raise
    except (
        OSError,
        EOFError,
        zipfile.BadZipFile,
        zlib.error,
        NotImplementedError,
        RuntimeError,
    ) as exc:
        # zipfile raises NotImplementedError / RuntimeError for member features a
        # corrupt local header can switch on (encryption, patched data).
        raise fail(f"member {key!r} is corrupt ({type(exc).__name__}: {exc}).") from None


def _read_npy_header(
    fh: IO[bytes], key: str, fail: Callable[[str], ScenarioFileError]
) -> tuple[tuple[int, ...], np.dtype, bool]:
    """``(shape, dtype, fortran_order)`` of a ``.npy`` stream, refusing object dtypes."""
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f".npy format version {version} is not read")
    except (ValueError, EOFError, SyntaxError, TypeError, OSError, zlib.error) as exc:
        raise fail(f"member {key!r} is corrupt: not a .npy array ({exc}).") from None
    if dtype.hasobject:
        raise fail(
            f"array {key!r} has dtype {dtype} (Python objects): refused, pickles are never loaded."
        )
    return tuple(shape), dtype, bool(fortran)


def _read_exactly(
    fh: IO[bytes], out: NDArray, key: str, fail: Callable[[str], ScenarioFileError]
) -> None:
    """Fill ``out`` from ``fh`` and check that the member ends there (and its CRC)."""
    view = memoryview(out).cast("B")
    got = 0
    while got < len(view):
        n = fh.readinto(view[got : got + (1 << 22)])  # type: ignore[attr-defined]
        if not n:
            raise fail(f"member {key!r} is truncated: {got} of {len(view)} data bytes.")
        got += n
    if fh.read(1):
        raise fail(f"member {key!r} has data after its declared array.")


def _read_header_text(
    zf: zipfile.ZipFile,
    members: dict[str, zipfile.ZipInfo],
    fail: Callable[[str], ScenarioFileError],
) -> str:
    info = members["header"]
    if info.file_size > MAX_HEADER_BYTES:
        raise fail(
            f"member 'header' declares {info.file_size} bytes, above MAX_HEADER_BYTES="
            f"{MAX_HEADER_BYTES}: it is not a header save_scenario wrote."
        )
    with _open_member(zf, info, "header", fail) as fh:
        shape, dtype, _ = _read_npy_header(fh, "header", fail)
        if shape != () or dtype.kind != "U":
            raise fail("its 'header' is not a single JSON string.")
        if fh.tell() + dtype.itemsize != info.file_size:  # type: ignore[attr-defined]
            raise fail(
                f"member 'header' declares {info.file_size} bytes, but its .npy header says "
                f"{fh.tell() + dtype.itemsize}: the member is corrupt."  # type: ignore[attr-defined]
            )
        out = np.empty((), dtype=dtype)
        _read_exactly(fh, out, "header", fail)
    return str(out.item())


def _declared_grid(header: dict, max_cells: int, fail: Callable[[str], ScenarioFileError]) -> Grid:
    try:
        grid = grid_from_spec(header["grid"])
    except GridError as exc:
        raise fail(f"bad grid spec: {exc}") from None
    if grid.n_cells > max_cells:
        raise fail(
            f"grid {grid!r} has {grid.n_cells} cells, above max_cells={max_cells}: pass a "
            "larger max_cells to load_scenario if the file is trusted."
        )
    return grid


def _expected_keys(
    n_maps: int, members: dict[str, zipfile.ZipInfo], fail: Callable[[str], ScenarioFileError]
) -> list[str]:
    """The array members of ``n_maps`` maps; every one present and no other member."""
    expected = []
    for k in range(n_maps):  # the first missing key is found by k <= len(members) / 4
        for f in _RISK_FIELDS:
            key = f"risk{k}_{f}"
            if key not in members:
                raise fail(f"array {key!r} is missing ({n_maps} maps are declared).")
            expected.append(key)
    extra = sorted(set(members) - set(expected) - {"header"})
    if extra:
        raise fail(
            f"member {extra[0] + '.npy'!r} is not part of the format ({n_maps} maps are "
            "declared): a scenario file holds only 'header' and the risk arrays."
        )
    return expected


def _read_array(
    zf: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    key: str,
    grid: Grid,
    fail: Callable[[str], ScenarioFileError],
) -> NDArray:
    n = grid.n_cells
    if info.file_size > _NPY_HEADER_MAX + 16 * n:
        raise fail(
            f"array {key!r} declares {info.file_size} bytes, more than ({n},) probabilities "
            f"of the {grid!r} take: the member is forged or belongs to another grid."
        )
    with _open_member(zf, info, key, fail) as fh:
        shape, dtype, _ = _read_npy_header(fh, key, fail)
        if shape != (n,):
            raise fail(f"array {key!r} has shape {shape}, expected ({n},) for the {grid!r}.")
        if dtype.kind != "f":
            raise fail(f"array {key!r} has dtype {dtype}, expected float64 probabilities.")
        if fh.tell() + n * dtype.itemsize != info.file_size:  # type: ignore[attr-defined]
            raise fail(
                f"array {key!r}: the member declares {info.file_size} bytes, its .npy header "
                f"{fh.tell() + n * dtype.itemsize}: the member is corrupt."  # type: ignore[attr-defined]
            )
        out = np.empty(n, dtype=dtype)
        _read_exactly(fh, out, key, fail)
    return out


def _parse_header(text: str, fail: Callable[[str], ScenarioFileError]) -> dict:
    try:
        header = json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, int digit limit, deep nesting
        raise fail(f"its header is not valid JSON ({type(exc).__name__}: {exc}).") from None
    if not isinstance(header, dict):
        raise fail("its header is not a JSON object.")
    if header.get("format") != FORMAT_NAME:
        raise fail(f"format is {header.get('format')!r}, expected {FORMAT_NAME!r}.")
    if type(header.get("version")) is not int or header["version"] != FORMAT_VERSION:
        raise fail(
            f"format version {header.get('version')!r} is not supported: this uavthreat reads "
            f"version {FORMAT_VERSION}; re-save the scenario with a matching version."
        )
    missing = [k for k in _HEADER_KEYS if k not in header]
    if missing:
        raise fail(f"header lacks the key(s) {missing}.")
    unknown = sorted(set(header) - set(_HEADER_KEYS) - set(_OPTIONAL_HEADER_KEYS))
    if unknown:
        raise fail(
            f"header has unknown key(s) {[short(k) for k in unknown[:5]]}: it was not written by "
            "save_scenario of this version."
        )
    n_maps = header["n_maps"]
    if not is_int(n_maps) or n_maps < 1:
        raise fail(f"n_maps={n_maps!r} must be an int >= 1.")
    if not isinstance(header["events"], list) or not isinstance(header["patrols"], list):
        raise fail("header 'events' and 'patrols' must be lists.")
    return header


def _build_scenario(
    header: dict, grid: Grid, data: dict, fail: Callable[[str], ScenarioFileError]
) -> Scenario:
    maps = []
    for k in range(header["n_maps"]):
        fields = {}
        for f in _RISK_FIELDS:
            key = f"risk{k}_{f}"
            fields[f] = data[key]  # dtype and shape checked by _read_array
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
        closed = header.get("closed_loop")
        extra: dict = {}
        if closed is not None:
            if not isinstance(closed, dict) or set(closed) != {"launch_interval", "loss_evidence"}:
                raise fail(
                    f"closed_loop={closed!r} must be {{'launch_interval': int, "
                    "'loss_evidence': bool}."
                )
            extra = closed  # checked by ClosedLoopScenario (a ScenarioError is caught below)
        cls = ClosedLoopScenario if closed is not None else Scenario
        return cls(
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
            **extra,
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
