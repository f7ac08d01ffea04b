"""Ray tests: run in .venv-ray by `make test-ray` (ray[rllib] pins gymnasium 1.2.2).

The main suite (`make test-main`, in .venv without Ray) leaves this directory out with
``--ignore=tests/ray``. Run on its own in an environment without Ray, the collection fails
on ``import ray`` instead of passing silently.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray instance with 2 CPUs for the whole session, shut down at the end."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    try:
        yield ray
    finally:
        ray.shutdown()
    assert not ray.is_initialized()
