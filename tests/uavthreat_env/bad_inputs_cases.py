"""Shared pieces of the property-based bad-input suite (tests/uavthreat_env/test_bad_inputs*.py).

``BAD`` draws ``(category, value)`` pairs of wrong inputs: wrong types (None, text, bytes, bool,
complex, dicts, objects), NaN and infinities, non-integral floats, out-of-range and huge
integers, and lists or arrays of the wrong shape or dtype. :func:`outcome` calls a function
and asserts the contract: a correct result, or a ``ValueError`` (subclasses allowed) whose
message names the argument; any other exception fails the test. Every call is counted in
:data:`COUNTS` by target, category and outcome (printed by the suite's last test).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable

import numpy as np
from hypothesis import strategies as st

#: (target, category, outcome) -> number of calls; outcome is "refused" or "accepted"
COUNTS: Counter = Counter()

# Integers that are wrong or dangerous almost everywhere; small valid ones come from
# the per-argument strategies. Huge values must be refused before anything is allocated.
HUGE_INTS = (10**9, 10**12, 2**31, 2**63, 10**30, -(2**63), -(10**12))
_SMALL_BAD_INTS = (-1, 0, -7)


def _tagged(category: str, strategy: st.SearchStrategy) -> st.SearchStrategy:
    return st.tuples(st.just(category), strategy)


BAD = st.one_of(
    _tagged("none", st.none()),
    _tagged("text", st.text(max_size=4) | st.sampled_from(["0.5", "1", "nan", "square8", ""])),
    _tagged("bytes", st.just(b"\x00\x01")),
    _tagged("bool", st.booleans() | st.just(np.bool_(True))),
    _tagged("complex", st.complex_numbers(max_magnitude=10, allow_nan=False) | st.just(1 + 0j)),
    _tagged("nan_inf", st.sampled_from([math.nan, math.inf, -math.inf, np.float64("nan")])),
    _tagged(
        "float",
        st.floats(-5, 50, allow_nan=False).filter(lambda x: x != int(x))
        | st.sampled_from([1.0, 2.0, 0.5, -0.5, 1e300]),
    ),
    _tagged("int_out_of_range", st.sampled_from(_SMALL_BAD_INTS) | st.integers(-3, 40)),
    _tagged("int_huge", st.sampled_from(HUGE_INTS)),
    _tagged(
        "list_wrong_shape",
        st.lists(st.integers(-2, 40), max_size=4)
        | st.lists(st.lists(st.floats(-1, 2) | st.just(float("nan")), max_size=3), max_size=3)
        | st.just([[0, 1], [2]])
        | st.just([None, 1]),
    ),
    _tagged("dict", st.dictionaries(st.text(max_size=3), st.integers(0, 3), max_size=2)),
    _tagged(
        "array_wrong",
        st.sampled_from(
            [
                np.zeros((2, 2, 2)),
                np.array([0.5, np.nan]),
                np.array(["a", "b"]),
                np.array([1 + 2j]),
                np.array([True, False]),
                np.array([0.5], dtype=object),
                np.empty(0),
                np.array(3.5),
                np.float32(0.25),
                np.int8(-3),
            ]
        ),
    ),
    _tagged("object", st.builds(object)),
)


def _names_in(message: str, names: Iterable[str]) -> bool:
    return any(n in message for n in names)


def outcome(
    target: str,
    category: str,
    fn: Callable[[], object],
    names: str | Iterable[str],
    check: Callable[[object], None] | None = None,
) -> str:
    """Call ``fn``: a result passes ``check`` (if given); a ValueError must name one of ``names``.

    Any other exception propagates (failing the test). Returns ``"refused"`` or ``"accepted"``.
    """
    names = [names] if isinstance(names, str) else list(names)
    try:
        result = fn()
    except ValueError as exc:
        msg = str(exc)
        assert _names_in(msg, names), f"{target}: message does not name {names}: {msg!r}"
        COUNTS[(target, category, "refused")] += 1
        return "refused"
    if check is not None:
        check(result)
    COUNTS[(target, category, "accepted")] += 1
    return "accepted"


def summary() -> str:
    """A markdown table of :data:`COUNTS`: calls per target and category, refused / accepted."""
    by_target: dict[str, Counter] = {}
    by_cat: dict[str, Counter] = {}
    for (target, cat, out), n in COUNTS.items():
        by_target.setdefault(target, Counter())[out] += n
        by_cat.setdefault(cat, Counter())[out] += n
    lines = ["| target | calls | refused | accepted |", "|---|---|---|---|"]
    for t, c in sorted(by_target.items()):
        lines.append(f"| {t} | {sum(c.values())} | {c['refused']} | {c['accepted']} |")
    lines += ["", "| category | calls | refused | accepted |", "|---|---|---|---|"]
    for t, c in sorted(by_cat.items()):
        lines.append(f"| {t} | {sum(c.values())} | {c['refused']} | {c['accepted']} |")
    total = sum(COUNTS.values())
    refused = sum(n for (_, _, o), n in COUNTS.items() if o == "refused")
    lines.append(f"\ntotal: {total} calls, {refused} refused, {total - refused} accepted")
    return "\n".join(lines)
