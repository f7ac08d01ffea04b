"""How many examples a property test draws, under ``make test`` and under ``make fuzz``.

Most property tests set their own ``max_examples``, a count that fits ``make test``'s time, and a
count a test sets wins over any profile's: the ``explore`` profile's ``max_examples`` reaches only
the tests that set none. So every test gives its count through :func:`examples`, which is that
count under ``make test`` and :data:`FUZZ_FACTOR` times it under ``make fuzz`` (``pytest
--hypothesis-profile=explore``; the hypothesis plugin loads the profile before the test modules
are imported).
"""

from __future__ import annotations

from hypothesis import settings

__all__ = ["FUZZ_FACTOR", "examples"]

#: How many times its ``make test`` count of examples a test draws under ``make fuzz``.
FUZZ_FACTOR = 10


def examples(n: int) -> int:
    """``n`` under the default profile, ``FUZZ_FACTOR * n`` under ``explore``."""
    return n * FUZZ_FACTOR if settings.get_current_profile_name() == "explore" else n
