"""The records file of a sweep, ``cells.jsonl``: one JSON line per finished cell, appended.

A sweep that is interrupted and started again reads it and runs only the missing cells.

Corrupt records are refused, not skipped: a line that is not a JSON object with a string
``cell_id`` (except a torn last line without its newline, which a crash leaves and which is
dropped) raises
:class:`SweepRecordError` naming the file and the line, and the runner refuses a record whose
fields do not match its cell (:func:`uavthreat.experiments.sweeps.cells.record_problem`). Skipping would
silently recompute, or worse keep, results of unknown origin; the message says which line to
delete.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

from uavthreat_env.atomic import write_text_atomic

__all__ = ["SweepRecordError", "append_record", "read_records"]


class SweepRecordError(ValueError):
    """A corrupt ``cells.jsonl``: the message names the file, the line or cell, and the fix."""


def read_records(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The finished cells of a ``cells.jsonl`` file, by cell id (the last record wins).

    A last line cut short by a crash (no newline: each record is appended with its newline
    in one write) is dropped and the file is rewritten without it (atomically), so that the
    next append starts on a fresh line. Any complete line that is not a cell record raises
    :class:`SweepRecordError`.
    """
    path = FilePath(path)
    if not path.exists():
        return {}
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    records: dict[str, dict[str, Any]] = {}
    good: list[bytes] = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line.decode("utf-8"))
            problem = ""
        except (ValueError, RecursionError) as exc:  # not JSON, not UTF-8, nested too deeply
            rec, problem = None, f"not JSON ({type(exc).__name__})"
        if not problem:
            if not isinstance(rec, dict):
                problem = f"a JSON {type(rec).__name__}, not an object"
            elif not isinstance(rec.get("cell_id"), str):
                problem = "no string 'cell_id'"
        if problem:
            raise SweepRecordError(
                f"{os.fspath(path)} line {i + 1} is not a cell record ({problem}): delete that "
                "line (or the file) to recompute, or give another --out."
            )
        records[rec["cell_id"]] = rec
        good.append(line)
    if tail:
        write_text_atomic(path, b"".join(g + b"\n" for g in good).decode())
    return records


def append_record(path: str | os.PathLike, record: Mapping[str, Any]) -> None:
    """Append one record as a line: one ``write`` of the whole line, then ``fsync``."""
    data = (json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n").encode()
    fd = os.open(os.fspath(path), os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        view = memoryview(data)
        while view:  # os.write may write less than asked (rare on local files)
            n = os.write(fd, view)
            view = view[n:]
        os.fsync(fd)
    finally:
        os.close(fd)
