"""Atomic file writes: a file is either complete or absent, never half written.

Used by the scenario file format (:mod:`uavthreat_env.scenarios.files`) and by every output of
the training runs, experiments and commands (figures, JSON, CSV: :func:`write_json`,
:func:`write_csv`, in a directory made by :func:`prepare_out_dir`). The data go to a temporary file in the destination directory, which
is flushed, synced and then renamed into place with ``os.replace`` (atomic on POSIX and
Windows within one file system).
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path as FilePath
from typing import IO

from .validation import check_path

__all__ = [
    "atomic_write",
    "write_text_atomic",
    "write_json",
    "write_csv",
    "check_out",
    "check_out_files",
    "prepare_out_dir",
]


@contextmanager
def atomic_write(
    path: str | os.PathLike,
    mode: str = "wb",
    encoding: str | None = None,
    *,
    error: type[ValueError] = ValueError,
) -> Iterator[IO]:
    """Open a temporary file for writing; on success rename it to ``path``, on error delete it.

    Parameters
    ----------
    path : str or PathLike
        Destination; its directory must exist. An existing file is replaced only on success.
    mode : {"wb", "w"}
    encoding : str, optional
        Text encoding for ``mode="w"`` (default UTF-8).
    error : type of ValueError
        Raised (naming ``path``) for a path that is not a string, names a directory or lies in a
        directory that does not exist; file-system failures while writing stay ``OSError``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(d / "a.txt", "w") as fh:
    ...     _ = fh.write("hello")
    >>> (d / "a.txt").read_text()
    'hello'
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode={mode!r} is not supported: use 'wb' (bytes) or 'w' (text).")
    dest = check_path("path", path, error=error)
    directory = os.path.dirname(dest) or "."
    if dest.endswith(os.sep) or os.path.isdir(dest):
        raise error(f"path={dest!r} is a directory: give the path of a file.")
    if not os.path.isdir(directory):
        raise error(
            f"path={dest!r} lies in {directory!r}, which is not a directory: create it first."
        )
    # a short hidden name beside the destination: the whole name of a long file (up to the
    # file system's 255 bytes) with a prefix and a suffix would not be a legal name itself
    stem = os.path.basename(dest)[:40]
    fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=".tmp", dir=directory)
    try:
        kwargs = {"encoding": encoding or "utf-8", "newline": ""} if mode == "w" else {}
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates the file 0600; give it the permissions of a plain open().
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, dest)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_write(path, "w") as fh:
        fh.write(text)


def check_out(out: str | os.PathLike) -> FilePath:
    """``out`` as a path, refused when empty (``""``, an unset shell variable, would be the
    working directory); nothing is created."""
    if isinstance(out, (str, os.PathLike)) and not os.fspath(out).strip():
        raise ValueError(
            f"--out {os.fspath(out)!r} is empty: give a directory for the outputs (use '.' "
            "for the working directory)."
        )
    return FilePath(check_path("--out", out))


def check_out_files(out: FilePath, files: Iterable[str]) -> None:
    """``ValueError`` if one of ``files`` (names a command will write in ``out``) stands there
    as a directory or another non-file; nothing is created."""
    for name in files:
        target = out / name
        if os.path.lexists(target) and not target.is_file():
            what = "a directory" if target.is_dir() else "not a regular file"
            raise ValueError(
                f"--out: {os.fspath(target)!r} is not a file, where the command writes one (it "
                f"is {what}): move it away, or give another --out directory."
            )


def prepare_out_dir(out: str | os.PathLike, files: Iterable[str] = ()) -> FilePath:
    """Create the output directory (and parents); ``ValueError`` if ``out`` is a file, empty
    (:func:`check_out`) or cannot be written (a read-only file system, no permission), or if
    one of ``files`` (the names the command will write there) stands as a directory or
    another non-file: refused before any output is written, so that no set of outputs is
    left half old and half new."""
    path = check_out(out)
    check_out_files(path, files)
    try:
        if path.exists() and not path.is_dir():
            raise ValueError(
                f"--out {os.fspath(out)!r} is a file: give a directory for the outputs."
            )
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):  # before any output: none is written half
            pass
    except OSError as exc:  # a parent is a file, no permission, a name too long, ...
        raise ValueError(
            f"--out {os.fspath(out)!r} cannot be created or written ({exc.strerror or exc}): "
            "give a directory that can be written."
        ) from None
    except ValueError as exc:
        if "--out" in str(exc):
            raise
        raise ValueError(f"--out {os.fspath(out)!r} is not a usable path: {exc}.") from None
    return path


def write_json(path: str | os.PathLike, data: object) -> None:
    """Write ``data`` as indented JSON, atomically."""
    write_text_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def write_csv(path: str | os.PathLike, rows: Iterable[Mapping[str, object]]) -> None:
    """Write dict rows as CSV (columns in order of first appearance), atomically."""
    rows = list(rows)
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buf.getvalue())
