"""Directories for the examples of the property suites.

Hypothesis runs one test body many times, so pytest's ``tmp_path`` (one per test) cannot give
each example its own directory. :func:`example_dir` makes one under a single root per session,
which ``tests/conftest.py`` removes when the session ends.
"""

from __future__ import annotations

import pathlib
import shutil
import tempfile

_root: list[pathlib.Path] = []


def example_dir() -> pathlib.Path:
    """A new empty directory of its own for one generated example."""
    if not _root:
        _root.append(pathlib.Path(tempfile.mkdtemp(prefix="uavthreat-examples-")))
    return pathlib.Path(tempfile.mkdtemp(dir=_root[0]))


def remove_example_dirs() -> None:
    """Remove every directory :func:`example_dir` made."""
    while _root:
        shutil.rmtree(_root.pop(), ignore_errors=True)
