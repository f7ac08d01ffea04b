"""``make fuzz`` draws more examples than ``make test`` in every property test."""

from __future__ import annotations

import re
from pathlib import Path

from hypothesis import settings

from tests.fuzzing import FUZZ_FACTOR, examples

TESTS = Path(__file__).resolve().parent


def test_fuzzing__explore_draws_fuzz_factor_times_the_examples():
    current = settings.get_current_profile_name()
    try:
        settings.load_profile("explore")
        assert examples(12) == 12 * FUZZ_FACTOR > 12
        assert settings.default.max_examples == FUZZ_FACTOR * 100
        settings.load_profile("deterministic")
        assert examples(12) == 12
    finally:
        settings.load_profile(current)


def test_fuzzing__no_test_sets_a_fixed_count_of_examples():
    # a literal count wins over the profile, and make fuzz would draw no more than make test
    fixed = [
        f"{path.relative_to(TESTS)}:{i}"
        for path in sorted(TESTS.rglob("*.py"))
        for i, line in enumerate(path.read_text().splitlines(), 1)
        if re.search(r"max_examples\s*=\s*\d", line)
    ]
    assert not fixed, f"give the count through tests.fuzzing.examples(n): {fixed}"
