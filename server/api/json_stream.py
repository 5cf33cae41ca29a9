"""Large JSON responses (a recording's samples, a trial's telemetry) streamed in bounded
chunks, each encoded in the worker process of server/offload.py.

One json.dumps of 16 MB is a single C call that holds the interpreter (and with it the
event loop and every thread of the server) for the better part of a second; encoded a
few thousand samples at a time, no step holds it for more than a few milliseconds. In a
worker thread even those steps, thousands of them for a large export, took the
interpreter from the watch's socket and the control loop, again and again; in a process
they hold a lock of their own. The body is the same JSON the whole document would give:
clients read it unchanged.
"""

from __future__ import annotations

import json
from collections.abc import AsyncIterator, Callable, Sequence
from typing import Any

import numpy as np
from fastapi.responses import StreamingResponse

from server import offload
from server.api.json_encode import (
    encode_column,
    encode_member,
    encode_rows,
    head_opening,
)

ROWS_PER_CHUNK = 4000  # about 200 kB of JSON for a recording's 7 columns


# A piece of the body: text as it is, or (function, arguments) giving it in the worker.
Piece = str | tuple[Callable[..., str], tuple[Any, ...]]


async def _pieces(parts: Sequence[Piece]) -> AsyncIterator[bytes]:
    for part in parts:
        text = part if isinstance(part, str) else await offload.run(part[0], *part[1])
        if text:
            yield text.encode()


def _chunked(encode: Callable[[np.ndarray], str], array: np.ndarray) -> list[Piece]:
    """array (rows, or one column) in pieces of ROWS_PER_CHUNK, comma-separated."""
    parts: list[Piece] = []
    for start in range(0, len(array), ROWS_PER_CHUNK):
        if start:
            parts.append(",")
        parts.append((encode, (array[start:start + ROWS_PER_CHUNK],)))
    return parts


def rows_response(document: dict[str, Any], key: str, rows: np.ndarray) -> StreamingResponse:
    """`document` with `key` set to `rows` (n x m, rounded to 5 decimals) as a list of
    lists, streamed."""
    parts: list[Piece] = [(head_opening, (document, key, "["))]
    parts += _chunked(encode_rows, rows)
    parts.append("]}")
    return StreamingResponse(_pieces(parts), media_type="application/json")


def columns_response(document: dict[str, Any], key: str, names: Sequence[str],
                     array: np.ndarray, after: dict[str, Any] | None = None
                     ) -> StreamingResponse:
    """`document` with `key` set to {name: column} for the columns of `array` (rounded to
    5 decimals), then the members of `after` (e.g. a trial's events), streamed."""
    parts: list[Piece] = [(head_opening, (document, key, "{"))]
    for i, name in enumerate(names):
        parts.append(("," if i else "") + json.dumps(name) + ":[")
        parts += _chunked(encode_column, array[:, i])
        parts.append("]")
    parts.append("}")
    for name, value in (after or {}).items():
        parts.append((encode_member, (name, value)))
    parts.append("}")
    return StreamingResponse(_pieces(parts), media_type="application/json")
