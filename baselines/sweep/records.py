"""The records file of a sweep, ``cells.jsonl``: one JSON line per finished cell, appended.

A sweep that is interrupted and started again reads it and runs only the missing cells.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

from uavthreat_env.atomic import write_text_atomic

__all__ = ["append_record", "read_records"]


def read_records(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The finished cells of a ``cells.jsonl`` file, by cell id (the last record wins).

    A last line cut short by a crash (no newline, or not JSON) is dropped and the file is
    rewritten without it (atomically), so that the next append starts on a fresh line.
    """
    path = FilePath(path)
    if not path.exists():
        return {}
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    records: dict[str, dict[str, Any]] = {}
    good: list[bytes] = []
    bad = 0
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            cell_id = rec["cell_id"]
        except (json.JSONDecodeError, KeyError, TypeError):
            if i == len(lines) - 1 and not tail:
                bad += 1  # a torn last line is expected after a crash; drop it
                continue
            raise ValueError(
                f"{os.fspath(path)} line {i + 1} is not a cell record: delete the file (or "
                "that line) to recompute, or give another --out."
            ) from None
        records[cell_id] = rec
        good.append(line)
    if tail or bad:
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
