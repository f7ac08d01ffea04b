"""Hypothesis profiles for the whole suite.

``make test`` runs the property suites derandomized: the examples come from a fixed seed,
so a green run on one machine is green on every machine, and a failure reproduces exactly.
``make fuzz`` runs them with fresh random examples and many more of them, to look for new
failures (``pytest --hypothesis-profile=explore``). Neither profile has a deadline: speed is
measured by the benchmarks, and a loaded machine or a first numba compile must not fail a test.
"""

from hypothesis import settings

settings.register_profile(
    "deterministic", derandomize=True, database=None, deadline=None, print_blob=True
)
settings.register_profile(
    "explore", derandomize=False, max_examples=2000, deadline=None, print_blob=True
)
settings.load_profile("deterministic")


def pytest_sessionfinish(session, exitstatus):
    """The property suites' example directories go when the session ends."""
    from tests.scratch import remove_example_dirs

    remove_example_dirs()
