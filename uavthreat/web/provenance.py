"""Which plan and map a number belongs to: content hashes of missions and plans.

Every result the server gives (exact numbers, Monte Carlo reports, replays) carries the hash
of the mission it was computed on, and a plan's numbers the hash of the plan; the page shows a
result only beside the plan it belongs to, and the report refuses results of another plan.

* :func:`mission_hash` covers what the numbers depend on: the grid, every cell's P(S) (its
  exact float64 bits), origin, target and the planning model (not the name or the source).
* :func:`plan_hash` covers the mission hash and the paths: the exact and Monte Carlo numbers
  of a plan are functions of the map and the paths alone.
* :func:`p_kill_hash` covers P(S) alone: the page sends an edit as the cells it changed on a
  map the server has seen (``p_kill_base``), named by this hash.

>>> from uavthreat_env import SquareGrid
>>> from uavthreat.web.mission import Mission
>>> import numpy as np
>>> m = Mission(SquareGrid(2, 2), np.zeros(4), (0, 0), (1, 1), "latent")
>>> len(mission_hash(m)), mission_hash(m) == mission_hash(m)
(32, True)
>>> plan_hash(mission_hash(m), [[0, 3]]) != plan_hash(mission_hash(m), [[0, 1, 3]])
True
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence

import numpy as np

from uavthreat.web.mission import Mission

__all__ = ["mission_hash", "plan_hash", "p_kill_hash"]


def mission_hash(mission: Mission) -> str:
    """32 hex digits of BLAKE2b over the grid, P(S), origin, target and model."""
    h = hashlib.blake2b(b"uavthreat-mission-v1", digest_size=16)
    h.update(json.dumps(mission.grid.spec(), sort_keys=True).encode())
    h.update(np.ascontiguousarray(mission.p_kill, dtype="<f8").tobytes())
    h.update(json.dumps([list(mission.origin), list(mission.target), mission.model]).encode())
    return h.hexdigest()


def plan_hash(mission_digest: str, paths: Sequence[Sequence[int]]) -> str:
    """32 hex digits of BLAKE2b over a mission hash and the paths (flat cell ids)."""
    h = hashlib.blake2b(b"uavthreat-plan-v1", digest_size=16)
    h.update(mission_digest.encode())
    h.update(json.dumps([[int(c) for c in p] for p in paths], separators=(",", ":")).encode())
    return h.hexdigest()


def p_kill_hash(p_kill: np.ndarray) -> str:
    """32 hex digits of BLAKE2b over the float64 bits of P(S)."""
    h = hashlib.blake2b(b"uavthreat-p-kill-v1", digest_size=16)
    h.update(np.ascontiguousarray(p_kill, dtype="<f8").tobytes())
    return h.hexdigest()
