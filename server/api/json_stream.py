"""Large JSON responses (a recording's samples, a trial's telemetry) streamed in bounded
chunks, each encoded in a worker thread.

One json.dumps of 16 MB is a single C call that holds the interpreter (and with it the
event loop and every thread of the server) for the better part of a second; encoded a
few thousand samples at a time, no step holds it for more than a few milliseconds and
the watch's sockets and the control loop run in between. The body is the same JSON the
whole document would give: clients read it unchanged.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Callable, Sequence
from functools import partial
from typing import Any

import numpy as np
from fastapi.responses import StreamingResponse

ROWS_PER_CHUNK = 4000  # about 200 kB of JSON for a recording's 7 columns
DECIMALS = 5


def _values(array: np.ndarray) -> list:
    """The array rounded, as lists; NaN and infinity as None (JSON has no such numbers:
    the browser's parser would refuse the whole document)."""
    rounded = np.round(array.astype(float), DECIMALS)
    finite = np.isfinite(rounded)
    if finite.all():
        return rounded.tolist()
    cells = rounded.astype(object)
    cells[~finite] = None
    return cells.tolist()


def _encode_rows(rows: np.ndarray) -> str:
    """Rows of a 2-D array as the inside of a JSON array of arrays ("[..],[..]")."""
    return json.dumps(_values(rows), separators=(",", ":"), allow_nan=False)[1:-1]


def _encode_column(column: np.ndarray) -> str:
    return json.dumps(_values(column), separators=(",", ":"), allow_nan=False)[1:-1]


def _encode_column_rows(array: np.ndarray, column: int, start: int, stop: int) -> str:
    """Rows start:stop of one column of a 2-D array, as _encode_column gives them."""
    return _encode_column(array[start:stop, column])


def _encode_member(name: str, value: Any) -> str:
    """`,"name":value`: one more member of a JSON object."""
    return "," + json.dumps(name) + ":" + json.dumps(value, separators=(",", ":"))


def _head(document: dict[str, Any], key: str) -> str:
    """The document's JSON up to the opening of its last member, `key`."""
    text = json.dumps({k: v for k, v in document.items() if k != key},
                      separators=(",", ":"))
    return (text[:-1] + "," if len(text) > 2 else "{") + json.dumps(key) + ":"


async def _pieces(parts: Sequence[Callable[[], str] | str]) -> AsyncIterator[bytes]:
    for part in parts:
        text = part if isinstance(part, str) else await asyncio.to_thread(part)
        if text:
            yield text.encode()


def _chunked(count: int, encode: Callable[[int, int], str]) -> list[Callable[[], str] | str]:
    parts: list[Callable[[], str] | str] = []
    for start in range(0, count, ROWS_PER_CHUNK):
        if start:
            parts.append(",")
        stop = min(start + ROWS_PER_CHUNK, count)
        parts.append(partial(encode, start, stop))
    return parts


def rows_response(document: dict[str, Any], key: str, rows: np.ndarray) -> StreamingResponse:
    """`document` with `key` set to `rows` (n x m, rounded to 5 decimals) as a list of
    lists, streamed."""
    parts: list[Callable[[], str] | str] = [lambda: _head(document, key) + "["]
    parts += _chunked(len(rows), lambda a, b: _encode_rows(rows[a:b]))
    parts.append("]}")
    return StreamingResponse(_pieces(parts), media_type="application/json")


def columns_response(document: dict[str, Any], key: str, names: Sequence[str],
                     array: np.ndarray, after: dict[str, Any] | None = None
                     ) -> StreamingResponse:
    """`document` with `key` set to {name: column} for the columns of `array` (rounded to
    5 decimals), then the members of `after` (e.g. a trial's events), streamed."""
    parts: list[Callable[[], str] | str] = [lambda: _head(document, key) + "{"]
    for i, name in enumerate(names):
        parts.append(("," if i else "") + json.dumps(name) + ":[")
        parts += _chunked(len(array), partial(_encode_column_rows, array, i))
        parts.append("]")
    parts.append("}")
    for name, value in (after or {}).items():
        parts.append(partial(_encode_member, name, value))
    parts.append("}")
    return StreamingResponse(_pieces(parts), media_type="application/json")
