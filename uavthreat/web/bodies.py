"""Request bodies and answers of the JSON API: size and depth limits, JSON without NaN, and
error messages fit for the page.

* :func:`read_body`: at most :data:`MAX_JSON_BODY` bytes of JSON, :data:`MAX_BODY` of an
  upload (413 beyond);
* :func:`parse_json`: an object nested at most :data:`MAX_DEPTH` levels (a 400 instead of a
  ``RecursionError`` for ``[`` x 100,000);
* :class:`SafeJSONResponse`: non-finite numbers as ``null``;
* :func:`public_message`: numpy reprs as plain numbers, paths relative to the server's
  directory, temporary paths hidden.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path as FilePath
from typing import Any

from starlette.requests import Request
from starlette.responses import JSONResponse

from uavthreat.web.mission import WebError

__all__ = [
    "MAX_BODY",
    "MAX_JSON_BODY",
    "MAX_DEPTH",
    "read_body",
    "parse_json",
    "SafeJSONResponse",
    "public_message",
]

#: Largest request body [bytes] (an upload's ``.npz`` bytes).
MAX_BODY = 32 * 1024 * 1024
#: Largest JSON request body [bytes]: a 500x500 mission is about 5 MB of JSON (6 MB with every
#: P(S) at full precision in exponent form), and parsing takes about 11 times the body's size
#: in Python objects, all built before the map's size is checked.
MAX_JSON_BODY = 8 * 1024 * 1024
#: Deepest nesting of a JSON body (a mission needs 4 levels, a Monte Carlo result 5).
MAX_DEPTH = 32


async def read_body(request: Request, raw: bool = False) -> bytes:
    """The body, at most :data:`MAX_JSON_BODY` bytes (:data:`MAX_BODY` for ``raw`` bytes)."""
    limit, what = (MAX_BODY, "bytes") if raw else (MAX_JSON_BODY, "JSON")
    size = request.headers.get("content-length")
    if size is not None and size.isdigit() and int(size) > limit:
        raise WebError(
            f"the request body has {size} bytes: the limit of a {what} body is {limit} "
            "(a 500x500 mission is about 6 MB of JSON).",
            413,
        )
    chunks, total = [], 0
    async for chunk in request.stream():
        total += len(chunk)
        if total > limit:
            raise WebError(
                f"the request body exceeds {limit} bytes, the limit of a {what} body.", 413
            )
        chunks.append(chunk)
    return b"".join(chunks)


def _check_depth(data: Any) -> None:
    """:class:`WebError` if ``data`` nests deeper than :data:`MAX_DEPTH` (walked iteratively)."""
    stack = [(data, 1)]
    while stack:
        obj, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise WebError(f"the request body nests deeper than {MAX_DEPTH} levels.")
        items = obj.values() if isinstance(obj, dict) else obj
        kinds = set(map(type, items))  # one pass in C over a long list of numbers
        if list in kinds or dict in kinds:
            stack.extend((v, depth + 1) for v in items if isinstance(v, (list, dict)))


def _object_of_unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object, refused when it repeats a key (json keeps the last one in silence)."""
    out = dict(pairs)
    if len(out) < len(pairs):
        seen: set[str] = set()
        twice = next(k for k, _ in pairs if k in seen or seen.add(k))  # type: ignore[func-returns-value]
        raise WebError(
            f"the request body gives the key {twice!r} twice in one object: give each key once."
        )
    return out


def parse_json(raw: bytes) -> dict[str, Any]:
    try:
        data = json.loads(raw, object_pairs_hook=_object_of_unique_keys)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise WebError(f"the request body is not JSON: {exc}.") from None
    except RecursionError:
        raise WebError(f"the request body nests deeper than {MAX_DEPTH} levels.") from None
    except WebError:  # a key given twice (_object_of_unique_keys)
        raise
    except ValueError:  # an integer past Python's int_max_str_digits (4300 digits)
        raise WebError(
            f"the request body holds an integer of more than {sys.get_int_max_str_digits()} "
            "digits: no field takes one; send numbers in their ranges (see docs/web.md)."
        ) from None
    if not isinstance(data, dict):
        raise WebError(f"the request body is a JSON {type(data).__name__}, not an object.")
    if raw.count(b"[") + raw.count(b"{") > MAX_DEPTH:  # else it cannot nest deeper
        _check_depth(data)
    return data


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities replaced by ``None`` (JSON has no such numbers)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


class SafeJSONResponse(JSONResponse):
    """JSON with non-finite numbers as ``null`` (e.g. the exposure of a UAV killed for sure)."""

    def render(self, content: Any) -> bytes:
        try:
            return super().render(content)
        except ValueError:  # only then pay for the walk over the content
            return super().render(_finite(content))


_NUMPY_REPR = re.compile(r"np\.(?:float|int|uint|bool|str)_?\d*\(([^()]*)\)")
_TEMP_PATH = re.compile(re.escape(tempfile.gettempdir()) + r"/[^\s'\"]+")


def public_message(text: str, root: FilePath) -> str:
    """An error message fit for the page: numpy reprs as plain numbers, paths relative to the
    server's directory, temporary paths hidden, at most 600 characters."""
    text = _NUMPY_REPR.sub(r"\1", text)
    base = os.fspath(root)
    text = text.replace(base + os.sep, "").replace(base, ".")
    text = _TEMP_PATH.sub("a temporary file", text)
    return text if len(text) <= 600 else text[:597] + "..."
