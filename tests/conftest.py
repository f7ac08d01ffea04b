"""Hypothesis profiles for the whole suite.

``make test`` runs the property suites derandomized: the examples come from a fixed seed,
so a green run on one machine is green on every machine, and a failure reproduces exactly.
``make fuzz`` runs them with fresh random examples and ten times as many of them, to look for
new failures (``pytest --hypothesis-profile=explore``; each test's own count is scaled by
:func:`tests.fuzzing.examples`). Neither profile has a deadline: speed is
measured by the benchmarks, and a loaded machine or a first numba compile must not fail a test.
"""

from hypothesis import settings

from tests.fuzzing import FUZZ_FACTOR

settings.register_profile(
    "deterministic", derandomize=True, database=None, deadline=None, print_blob=True
)
settings.register_profile(
    "explore",
    derandomize=False,
    max_examples=FUZZ_FACTOR * settings.default.max_examples,  # for tests that set no count
    deadline=None,
    print_blob=True,
)
settings.load_profile("deterministic")


def pytest_sessionfinish(session, exitstatus):
    """The property suites' example directories go when the session ends."""
    from tests.scratch import remove_example_dirs

    remove_example_dirs()
