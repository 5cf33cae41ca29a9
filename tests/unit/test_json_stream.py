"""Streamed JSON responses (server.api.json_stream) read back as the whole document would:
the console's Training and Replay pages parse them unchanged; and big ones come in
many bounded pieces."""

from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest

from server.api.json_stream import ROWS_PER_CHUNK, columns_response, rows_response


def body_pieces(response) -> list[bytes]:  # noqa: ANN001
    async def collect() -> list[bytes]:
        return [piece async for piece in response.body_iterator]
    return asyncio.run(collect())


@pytest.mark.parametrize("n", [0, 1, ROWS_PER_CHUNK, 3 * ROWS_PER_CHUNK + 7])
def test_rows_read_back_as_the_whole_document(n: int) -> None:
    rng = np.random.default_rng(n)
    rows = rng.normal(size=(n, 7)) * 1000
    document = {"id": 3, "gestures": ["circle"], "note": "a \"quoted\" é", "columns": ["t"]}
    read = json.loads(b"".join(body_pieces(rows_response(dict(document), "data", rows))))
    assert read == {**document, "data": np.round(rows, 5).tolist()}


@pytest.mark.parametrize("n", [0, 5, 2 * ROWS_PER_CHUNK + 1])
def test_columns_read_back_as_the_whole_document(n: int) -> None:
    array = np.arange(n * 3, dtype="<f4").reshape(n, 3) / 7
    events = [{"t": 1.5, "gesture": "circle"}]
    response = columns_response({"trial_id": 9, "rows": n}, "data", ("t", "v", "x"), array,
                                after={"events": events})
    read = json.loads(b"".join(body_pieces(response)))
    assert read == {"trial_id": 9, "rows": n,
                    "data": {name: np.round(array[:, i].astype(float), 5).tolist()
                             for i, name in enumerate(("t", "v", "x"))},
                    "events": events}


def test_a_big_array_comes_in_bounded_pieces() -> None:
    rows = np.ones((300_000, 7)) * 1.23456
    pieces = body_pieces(rows_response({"id": 1}, "data", rows))
    assert len(pieces) >= 300_000 // ROWS_PER_CHUNK
    assert max(len(p) for p in pieces) < 1_000_000


def test_non_finite_values_come_as_null_so_the_document_still_parses() -> None:
    rows = np.array([[1.0, np.nan], [np.inf, -2.5]])
    read = json.loads(b"".join(body_pieces(rows_response({}, "data", rows))))
    assert read == {"data": [[1.0, None], [None, -2.5]]}
    read = json.loads(b"".join(body_pieces(columns_response({}, "data", ("a", "b"), rows))))
    assert read == {"data": {"a": [1.0, None], "b": [None, -2.5]}}
