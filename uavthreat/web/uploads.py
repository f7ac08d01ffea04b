"""Scenario files the page reads (uploads, files in the server's directory) in bounded memory,
and the words for the files it writes (a save's errors, a download's name).

:func:`read_scenario_file` is :func:`uavthreat_env.scenarios.load_scenario` with the page's
size limit as its ``max_cells``: the library checks the grid a file declares, and every
member's declared size, before it decompresses anything, so a small file declaring a huge map
is refused (413) without the memory it would take. Errors name the file as the analyst knows
it (the upload, or its path in the server's directory), never a temporary path.
"""

from __future__ import annotations

import errno
import os
import re
import urllib.parse
from pathlib import Path as FilePath

from uavthreat.web.mission import MAX_SIDE, WebError, check_scenario_team
from uavthreat_env import Scenario
from uavthreat_env.scenarios import ScenarioFileError, load_scenario

__all__ = [
    "MAX_CELLS",
    "read_scenario_file",
    "scenario_file_error",
    "save_error",
    "attachment_header",
]

#: Largest grid a file may declare (the page's limit on each side, squared).
MAX_CELLS = MAX_SIDE * MAX_SIDE
_TOO_LARGE = re.compile(r"has (\d+) cells, above max_cells")


def scenario_file_error(exc: ScenarioFileError, path: FilePath, shown_as: str) -> WebError:
    """The page's error for a file ``load_scenario`` refused (413 for a map above the limit)."""
    text = str(exc).replace(repr(os.fspath(path)), shown_as).replace(os.fspath(path), shown_as)
    big = _TOO_LARGE.search(text)
    if big:
        return WebError(
            f"{shown_as} declares a map of {int(big.group(1))} cells: the page takes at most "
            f"{MAX_SIDE}x{MAX_SIDE} = {MAX_CELLS} cells; use the library or the CLI for "
            "larger maps.",
            413,
        )
    return WebError(text)


def read_scenario_file(path: FilePath, shown_as: str) -> Scenario:
    """The scenario in ``path``; :class:`WebError` (400, 413 for a map above the limit, 400
    for a team above :data:`~uavthreat.web.mission.MAX_UAVS`)."""
    try:
        sc = load_scenario(path, max_cells=MAX_CELLS)
    except ScenarioFileError as exc:
        raise scenario_file_error(exc, path, shown_as) from None
    return check_scenario_team(sc, shown_as)


_SAVE_ADVICE = {
    errno.EEXIST: "a part of it is a file, not a directory: choose another directory",
    errno.ENOTDIR: "a part of it is a file, not a directory: choose another directory",
    errno.EISDIR: "it is a directory: give a file name ending in .npz",
    errno.ENAMETOOLONG: "a name in it is too long: give a shorter file name",
    errno.EACCES: "the server may not write there: choose another directory",
    errno.EPERM: "the server may not write there: choose another directory",
    errno.EROFS: "the file system is read-only: choose another directory",
    errno.ENOSPC: "the disk is full: free space or choose another disk",
}


def save_error(exc: OSError, value: str, path: FilePath, root: FilePath) -> WebError:
    """A 400 naming ``path`` for an ``OSError`` of a save: the reason in words and what to do,
    the failing part of the path only when it is the file or one of its directories (never
    the hidden temporary file the atomic write uses)."""
    reason = exc.strerror or type(exc).__name__
    failed = FilePath(os.fsdecode(exc.filename)) if exc.filename is not None else None
    if failed is not None and not failed.is_absolute():
        failed = root / failed
    if failed is not None and (failed == path or failed in path.parents) and failed != root:
        reason = f"{os.fspath(failed.relative_to(root))!r}: {reason}"
    advice = _SAVE_ADVICE.get(exc.errno, "choose another path")
    return WebError(f"path {value!r} cannot be written ({reason}): {advice}.")


def attachment_header(name: str, suffix: str) -> str:
    """A ``content-disposition`` naming the file after ``name``: letters, digits, ``-`` and
    ``_`` kept (others as ``_``), as UTF-8 in ``filename*`` (RFC 5987) with an ASCII
    ``filename`` for clients without it (headers are Latin-1: "任务" cannot go in as it is)."""
    kept = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)
    plain = "".join(ch if ch.isascii() else "_" for ch in kept)
    if not any(ch.isalnum() for ch in plain):
        plain = "mission"
    utf8 = urllib.parse.quote(f"{kept or 'mission'}{suffix}", safe="")
    return f"attachment; filename=\"{plain}{suffix}\"; filename*=UTF-8''{utf8}"
