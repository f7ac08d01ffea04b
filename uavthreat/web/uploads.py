"""Scenario files the page reads (uploads, files in the server's directory) in bounded memory.

:func:`read_scenario_file` is :func:`uavthreat_env.scenarios.load_scenario` with the page's
size limit as its ``max_cells``: the library checks the grid a file declares, and every
member's declared size, before it decompresses anything, so a small file declaring a huge map
is refused (413) without the memory it would take. Errors name the file as the analyst knows
it (the upload, or its path in the server's directory), never a temporary path.
"""

from __future__ import annotations

import os
import re
from pathlib import Path as FilePath

from uavthreat.web.mission import MAX_SIDE, WebError, check_scenario_team
from uavthreat_env import Scenario
from uavthreat_env.scenarios import ScenarioFileError, load_scenario

__all__ = ["MAX_CELLS", "read_scenario_file", "scenario_file_error"]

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
