"""Edits sent as changes: a mission's P(S) given as the cells changed on a map the server has.

Every edit replans, and sending the whole map each time (a 300x300 map is 720 kB of float64)
costs more than planning it. So the page may send, instead of ``p_kill`` or ``p_kill_b64``::

    "p_kill_base": "<p_kill_hash of a map the server answered for>",
    "p_kill_changes": {"cells": [flat ids], "values": [P(S) per cell]}

and the server rebuilds the map from the last few maps it planned on (:class:`PKillStore`,
by :func:`uavthreat.web.provenance.p_kill_hash`; every answer of ``/api/plan`` names its map's
hash in ``p_kill_hash``). A base the server no longer has is a 409 telling the page to send the
whole map, which it then does. The rebuilt map is the map: the same float64 values, and the
mission is checked as any other.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavthreat.web.mission import WebError, check_keys
from uavthreat.web.provenance import p_kill_hash

__all__ = ["PKillStore", "BASE_UNKNOWN"]

#: The start of the 409 message for a base the server does not have (the page resends).
BASE_UNKNOWN = "p_kill_base is not a map this server has"


class PKillStore:
    """The P(S) maps of the last requests, by hash, within ``max_bytes``."""

    def __init__(self, max_bytes: int = 64 * 2**20) -> None:
        self._maps: OrderedDict[str, NDArray[np.float64]] = OrderedDict()
        self._bytes = 0
        self._max = max_bytes
        self._lock = threading.Lock()

    def add(self, p_kill: NDArray[np.float64]) -> str:
        digest = p_kill_hash(p_kill)
        with self._lock:
            if digest not in self._maps:
                self._maps[digest] = p_kill
                self._bytes += p_kill.nbytes
            self._maps.move_to_end(digest)
            while self._bytes > self._max and len(self._maps) > 1:
                _, old = self._maps.popitem(last=False)
                self._bytes -= old.nbytes
        return digest

    def get(self, digest: str) -> NDArray[np.float64] | None:
        with self._lock:
            return self._maps.get(digest)

    def expand(self, mission: object) -> object:
        """``mission`` with ``p_kill_base`` and ``p_kill_changes`` replaced by the map they
        give (as ``p_kill``); any other mission as it is."""
        if not isinstance(mission, dict):
            return mission
        if "p_kill_base" not in mission:
            if "p_kill_changes" in mission:
                raise WebError(
                    "mission gives p_kill_changes without p_kill_base: name the map they "
                    "change (its p_kill_hash), or send the whole map as p_kill."
                )
            return mission
        both = [k for k in ("p_kill", "p_kill_b64") if k in mission]
        if both:
            raise WebError(
                f"mission gives p_kill_base and {both[0]}: send the map once, either as "
                "p_kill_base with p_kill_changes or whole as p_kill or p_kill_b64."
            )
        base = mission["p_kill_base"]
        p = self.get(base) if isinstance(base, str) else None
        if p is None:
            raise WebError(
                f"{BASE_UNKNOWN} (it was forgotten or the server restarted): send the whole "
                "map as p_kill or p_kill_b64.",
                409,
            )
        changes = mission.get("p_kill_changes")
        cells, values = _changes(changes, p.size)
        out = p.copy()
        out[cells] = values  # checked as probabilities with the rest of the mission
        rest: dict[str, Any] = {
            k: v for k, v in mission.items() if k not in ("p_kill_base", "p_kill_changes")
        }
        return {**rest, "p_kill": out}


def _changes(changes: object, n: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    if not isinstance(changes, dict):
        raise WebError("p_kill_changes must be an object {'cells': [...], 'values': [...]}.")
    check_keys(changes, ("cells", "values"), "mission.p_kill_changes")
    cells, values = changes.get("cells"), changes.get("values")
    if not isinstance(cells, list) or not isinstance(values, list) or len(cells) != len(values):
        raise WebError("p_kill_changes needs lists 'cells' and 'values' of the same length.")
    if any(type(c) is not int or not 0 <= c < n for c in cells):
        raise WebError(f"p_kill_changes cells must be flat cell ids (ints in [0, {n})).")
    if any(type(v) not in (int, float) for v in values):
        raise WebError("p_kill_changes values must be numbers P(S) in [0, 1].")
    if len(set(cells)) < len(cells):  # which of its two values would hold is not said
        twice = next(c for c in cells if cells.count(c) > 1)
        raise WebError(f"p_kill_changes names cell {twice} twice: give each cell once.")
    idx = np.asarray(cells, dtype=np.int64) if cells else np.zeros(0, dtype=np.int64)
    return idx, np.asarray(values, dtype=np.float64) if values else np.zeros(0)
