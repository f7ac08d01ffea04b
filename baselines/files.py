"""Reading the files of a run directory that anyone may have replaced: regular files only.

:func:`read_regular_file` opens without blocking and checks what it opened, so a FIFO, a
device or a directory put where a run's file belongs is refused at once (a plain ``open`` of
a FIFO waits for a writer forever), and a file larger than its kind can be is refused before
it is read. Used for the model files and records of training runs
(:mod:`baselines.training.model_io`) and the run records of the RL benchmark.
"""

from __future__ import annotations

import os
import stat

__all__ = ["read_regular_file"]


def read_regular_file(
    path: str | os.PathLike,
    limit: int,
    what: str = "",
    *,
    error: type[ValueError] = ValueError,
) -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``limit`` bytes.

    ``error`` (a ``ValueError``; its message names ``what`` and the path) for a path that
    does not exist, is not a regular file, or is larger than ``limit``; ``OSError`` stays for
    a file that cannot be read (no permission).
    """
    name = os.fspath(path)
    label = f"{what} {name!r}" if what else repr(name)
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise error(f"{label} does not exist.") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise error(f"{label} is not a regular file (a directory, pipe or device).")
    with os.fdopen(fd, "rb") as f:
        if st.st_size > limit:
            raise error(f"{label} has {st.st_size} bytes, more than the {limit} allowed.")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise error(f"{label} grew beyond the {limit} bytes allowed while it was read.")
    return data
