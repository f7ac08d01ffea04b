"""Error types shared by the simulation core and its adapters."""

from __future__ import annotations

__all__ = ["SimError"]


class SimError(ValueError):
    """A simulator argument or action that is not valid; the message says what to give instead."""
