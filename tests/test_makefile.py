"""The Makefile's pytest recipes, checked on its text.

Ray lives in its own venv (``.venv-ray``: ray[rllib] pins an older gymnasium), so a pytest run
in the main venv that collects ``tests/ray`` stops at collection on ``import ray`` before any
test runs. Every recipe that runs pytest with the main venv's ``$(PY)`` must leave that folder
out, and the Ray recipe must run it.
"""

from __future__ import annotations

import re
from pathlib import Path

MAKEFILE = Path(__file__).resolve().parents[1] / "Makefile"


def recipes() -> dict[str, list[str]]:
    """``target -> recipe lines`` of the Makefile (rules with a tab-indented recipe)."""
    out: dict[str, list[str]] = {}
    target = None
    for line in MAKEFILE.read_text().splitlines():
        rule = re.match(r"^([A-Za-z][\w-]*)\s*:(?!=)", line)
        if rule:
            target = rule.group(1)
            out[target] = []
        elif line.startswith("\t") and target is not None:
            out[target].append(line.strip())
        elif line.strip() and not line.startswith("#"):
            target = None
    return out


def test_makefile__main_venv_pytest_runs_leave_the_ray_tests_out():
    runs = {
        target: line
        for target, lines in recipes().items()
        for line in lines
        if line.startswith("$(PY) -m pytest")
    }
    assert {"test-main", "fuzz"} <= set(runs), runs
    missing = {t: line for t, line in runs.items() if "--ignore=tests/ray" not in line.split()}
    assert not missing, f"pytest in .venv (no Ray) collects tests/ray: {missing}"


def test_makefile__the_ray_venv_runs_the_ray_tests():
    lines = recipes()["test-ray"]
    assert any(line.startswith("$(PY_RAY) -m pytest") and "tests/ray" in line for line in lines)
