"""Argument checks shared by every layer: one helper for each kind of check.

Each helper takes the argument's ``name`` (so the message names it), the value, and an optional
``error`` class (a :class:`ValueError` subclass such as ``SimError`` or ``GridError``, so callers
keep raising their own type). Messages say what was given and what to give instead.

Rules applied everywhere:

* an integer is a Python ``int`` or a numpy integer, never a ``bool`` and never a float
  (``3.7`` and ``3.0`` are refused, not truncated);
* a real number is an ``int``, ``float`` or numpy real scalar, never a ``bool``, ``str`` or
  complex number; NaN and infinities are refused unless ``finite=False``;
* arrays of cell ids must have an integer dtype; arrays of probabilities a real (not complex,
  not object) dtype with every entry in ``[0, 1]``.

Examples
--------
>>> check_int("n_uavs", 3, lo=1)
3
>>> check_int("n_uavs", 2.0, lo=1)
Traceback (most recent call last):
...
ValueError: n_uavs=2.0 is not an integer: give an int >= 1.
"""

from __future__ import annotations

import math
import os
import unicodedata
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MAX_STEPS",
    "check_name",
    "check_map_seeds",
    "as_generator",
    "check_bool",
    "check_cell_ids",
    "check_choice",
    "check_count",
    "range_words",
    "check_int",
    "check_int_pair",
    "check_path",
    "check_probabilities",
    "check_probability",
    "check_real",
    "check_reals",
    "check_seed",
    "is_int",
    "try_asarray",
]

#: The largest step count (time limits, event steps, report periods, launch intervals) and team
#: size: the simulator counts them in 32-bit integers.
MAX_STEPS = 2**31 - 1
#: The longest scenario or mission name [characters].
MAX_NAME_LENGTH = 256


def is_int(value: object) -> bool:
    """True for a Python or numpy integer that is not a ``bool``."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def range_words(lo: float | None, hi: float | None, lo_open: bool = False) -> str:
    """``"in [lo, hi]"`` (``"(lo"`` when ``lo_open``), ``">= lo"``, ``"<= hi"`` or ``""``: a
    range in the words of the checks' messages (None: no bound)."""
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo}, {hi}]"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo}"
    if hi is not None:
        return f"<= {hi}"
    return ""


def check_int(
    name: str,
    value: object,
    lo: int | None = None,
    hi: int | None = None,
    hint: str = "",
    error: type[ValueError] = ValueError,
) -> int:
    """Return ``value`` as an ``int`` in ``[lo, hi]``, or raise ``error`` naming ``name``.

    ``hint`` (optional) says what the argument means, e.g. ``"give the team size"``.
    """
    want = " ".join(w for w in ("an int", range_words(lo, hi)) if w)
    tail = f"{hint}" if hint else f"give {want}"
    if not is_int(value):
        raise error(f"{name}={value!r} is not an integer: {tail}.")
    v = int(value)  # type: ignore[arg-type]
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise error(f"{name}={v!r} is out of range (want {want}): {tail}.")
    return v


def check_count(
    name: str, value: object, lo: int = 0, hint: str = "", error: type[ValueError] = ValueError
) -> int:
    """A step count, team size or index: an ``int`` in ``[lo, MAX_STEPS]`` (:func:`check_int`),
    so that the simulator's 32-bit counters hold it."""
    return check_int(name, value, lo, MAX_STEPS, hint=hint, error=error)


def check_int_pair(
    name: str, value: object, what: str, *, error: type[ValueError] = ValueError
) -> tuple[int, int]:
    """The two ints of a pair such as ``(row, col)`` or ``(lo, hi)`` (any sequence of two ints,
    bools refused); else ``error``: "``name``=value is not ``what``."."""
    try:
        a, b = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise error(f"{name}={value!r} is not {what}.") from None
    if not (is_int(a) and is_int(b)):
        raise error(f"{name}={value!r} is not {what}.")
    return int(a), int(b)


# Alike in shape to other signatures (planners.refine.polygonal_path) only.
def check_real(
    name: str,
    value: object,
    lo: float | None = None,
    hi: float | None = None,
    *,
    finite: bool = True,
    hint: str = "",
    error: type[ValueError] = ValueError,
) -> float:
    """Return ``value`` as a ``float`` in ``[lo, hi]``; refuse bool, str, complex, NaN, inf."""
    want = " ".join(w for w in ("a real number", range_words(lo, hi)) if w)
    tail = hint if hint else f"give {want}"
    ok_type = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    if not ok_type:
        raise error(f"{name}={value!r} is not a real number: {tail}.")
    v = float(value)  # type: ignore[arg-type]
    if math.isnan(v) or (finite and math.isinf(v)):
        raise error(f"{name}={value!r} is not finite: {tail}.")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise error(f"{name}={value!r} is out of range (want {want}): {tail}.")
    return v


def check_probability(
    name: str, value: object, hint: str = "", error: type[ValueError] = ValueError
) -> float:
    """Return ``value`` as a ``float`` probability in ``[0, 1]``."""
    return check_real(
        name, value, 0.0, 1.0, hint=hint or "give a probability in [0, 1]", error=error
    )


def check_bool(name: str, value: object, error: type[ValueError] = ValueError) -> bool:
    """``value`` as a ``bool``: ``True``/``False`` or a numpy bool (no truthiness of other types)."""
    if not isinstance(value, (bool, np.bool_)):
        raise error(f"{name}={value!r} is not a bool: give True or False.")
    return bool(value)


_MISSING = object()


def check_choice(
    name: str, value: object, choices: Iterable[Any], error: type[ValueError] = ValueError
) -> Any:
    """The one of ``choices`` that ``value`` equals (compared with ``==``, hashable or not) and
    is of the type of (``True`` is not ``1``); a ``str`` subclass such as ``numpy.str_`` is a
    string, and the plain choice is returned."""
    options = tuple(choices)

    def same(c: Any) -> bool:
        kind = type(value) is type(c) or (isinstance(c, str) and isinstance(value, str))
        return kind and bool(value == c)

    try:
        match = next((c for c in options if same(c)), _MISSING)
    except Exception:  # a value whose == raises is not one of the choices
        match = _MISSING
    if match is _MISSING:
        raise error(f"{name}={value!r} is unknown: use one of {', '.join(map(repr, options))}.")
    return match


def check_path(name: str, value: object, error: type[ValueError] = ValueError) -> str:
    """A file path (``str`` or ``os.PathLike``) as ``str``; empty paths and NUL bytes refused."""
    try:
        path = os.fspath(value)  # type: ignore[arg-type]
    except TypeError:
        path = None
    if not isinstance(path, str) or not path or "\0" in path:
        raise error(f"{name}={value!r} is not a file path: give a str or pathlib.Path.")
    return path


def check_seed(name: str, seed: object, error: type[ValueError] = ValueError) -> int | None:
    """``None`` or a non-negative ``int`` seed (bool, float, str refused)."""
    if seed is None:
        return None
    return check_int(
        name, seed, lo=0, hint="give a non-negative int, a numpy Generator or None", error=error
    )


def as_generator(
    seed: object, name: str = "seed", error: type[ValueError] = ValueError
) -> np.random.Generator:
    """A ``numpy.random.Generator`` from ``None``, a non-negative int, or a Generator (as is)."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(check_seed(name, seed, error=error))


def try_asarray(value: object) -> NDArray[Any] | None:
    """``numpy.asarray(value)``, or ``None`` where numpy refuses ``value`` (ragged nested lists,
    an ``__array__`` that fails): the caller raises its own error for it."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError):
        return None


def holds_bool(value: object) -> bool:
    """True when a (nested) list or tuple holds a ``bool``: numpy casts ``[True, 2]`` to int64
    and ``[True, 0.5]`` to float64, so the dtype alone does not show it."""
    if not isinstance(value, (list, tuple)):
        return False
    kinds = set(map(type, value))  # one pass in C: a map sent as a list has 10^5 numbers
    if bool in kinds or np.bool_ in kinds:
        return True
    if list in kinds or tuple in kinds:
        return any(holds_bool(v) for v in value if isinstance(v, (list, tuple)))
    return False


def check_cell_ids(
    name: str,
    cells: object,
    n_cells: int,
    *,
    ndim: int | None = 1,
    error: type[ValueError] = ValueError,
) -> NDArray[np.int64]:
    """Flat cell ids in ``[0, n_cells)`` as an int64 array; floats and bools are refused.

    A scalar is accepted when ``ndim`` is 1 (it becomes a one-element array); ``ndim=None``
    keeps any shape.
    """
    if is_int(cells):
        if not 0 <= int(cells) < n_cells:  # before int64 conversion: 2**63 does not fit
            raise error(
                f"{name} has cell id {int(cells)} outside [0, {n_cells}): give flat ids of the grid."
            )
        arr = raw = np.asarray([cells], dtype=np.int64)
    else:
        raw = try_asarray(cells)
        if raw is None:
            raise error(
                f"{name}={cells!r} is not a sequence of cell ids: give ints in [0, {n_cells})."
            )
        if raw.size == 0:
            arr = np.zeros(raw.shape, dtype=np.int64)
        elif raw.dtype.kind not in "iu":
            raise error(
                f"{name} has entries of type {raw.dtype} (e.g. {raw.reshape(-1)[0]!r}): "
                f"cell ids are ints in [0, {n_cells}); floats are not truncated."
            )
        elif holds_bool(cells):
            raise error(
                f"{name} holds a bool: cell ids are ints in [0, {n_cells}); True is not cell 1."
            )
        else:
            arr = raw.astype(np.int64)
    if ndim is not None and arr.ndim != ndim:
        raise error(f"{name} has shape {arr.shape}: give a {ndim}-d array of cell ids.")
    if arr.size and (arr.min() < 0 or arr.max() >= n_cells):
        # the given value, not its int64 cast (a uint64 above 2**63 wraps to a negative id)
        bad = raw[((arr < 0) | (arr >= n_cells)).reshape(raw.shape)].reshape(-1)[0]
        raise error(
            f"{name} has cell id {int(bad)} outside [0, {n_cells}): give flat ids of the grid."
        )
    return arr


def check_reals(
    name: str,
    values: object,
    *,
    what: str = "real numbers",
    error: type[ValueError] = ValueError,
) -> NDArray[np.float64]:
    """A float64 array of ``values`` (any shape), which must hold integers or floats: complex,
    bool, string and object arrays are refused, never cast (NaN and infinities are the
    caller's to check)."""
    raw = try_asarray(values)
    if raw is None:
        raise error(f"{name} is not an array: give {what}.")
    if raw.dtype.kind not in "iuf":
        raise error(
            f"{name} has dtype {raw.dtype}: give {what} "
            "(complex, bool, string and object arrays are refused)."
        )
    if holds_bool(values):
        raise error(f"{name} holds a bool: give {what}; True is not read as 1.")
    return raw.astype(np.float64)


def check_probabilities(
    name: str,
    values: object,
    shape: tuple[int, ...] | None = None,
    *,
    error: type[ValueError] = ValueError,
) -> NDArray[np.float64]:
    """A float64 array of probabilities in ``[0, 1]`` (complex, object, bool and NaN refused)."""
    arr = check_reals(name, values, what="real probabilities in [0, 1]", error=error)
    if shape is not None and arr.shape != tuple(shape):
        if arr.ndim == 0 and len(shape) == 1:
            arr = np.full(shape, float(arr))
        else:
            raise error(f"{name} has shape {arr.shape}: give shape {tuple(shape)}.")
    if arr.size:
        bad = ~((arr >= 0.0) & (arr <= 1.0))  # NaN fails both comparisons
        if bad.any():
            v = float(arr[bad].reshape(-1)[0])  # 1.5, not np.float64(1.5)
            raise error(f"{name} has entry {v!r} outside [0, 1]: give probabilities in [0, 1].")
    return arr


def check_map_seeds(map_seeds: object, name: str = "map_seeds") -> tuple[int, int] | None:
    """``None`` or a seed range ``(lo, hi)`` with ``0 <= lo < hi`` (``range`` accepted)."""
    if map_seeds is None:
        return None
    if isinstance(map_seeds, range):
        if map_seeds.step != 1:
            raise ValueError(f"{name}={map_seeds!r} must be a contiguous range (step 1).")
        map_seeds = (map_seeds.start, map_seeds.stop)
    what = "a seed range: give two ints (lo, hi) with 0 <= lo < hi"
    lo, hi = check_int_pair(name, map_seeds, what)
    if not 0 <= lo < hi:
        raise ValueError(f"{name}={map_seeds!r} is not {what}.")
    return lo, hi


def check_name(name: str, value: object, *, error: type[ValueError] = ValueError) -> str:
    """A printable name: a ``str`` of at most :data:`MAX_NAME_LENGTH` characters with no control
    characters (a name is printed to terminals and pages: an escape code could rewrite them)."""
    if not isinstance(value, str):
        raise error(f"{name}={value!r} is not a string: give a name.")
    if len(value) > MAX_NAME_LENGTH:
        raise error(
            f"{name} has {len(value)} characters: give a name of at most {MAX_NAME_LENGTH}."
        )
    bad = [ch for ch in value if unicodedata.category(ch) == "Cc"]
    if bad:
        raise error(
            f"{name}={value!r} holds control characters ({sorted(set(map(ord, bad)))}): give a "
            "name of printable characters."
        )
    return value
