"""The pure encoders of json_stream.py's pieces, in a module of their own: they run in
server/offload.py's worker process, which imports only this (json, numpy), not the web
framework.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

DECIMALS = 5


def values(array: np.ndarray) -> list:
    """The array rounded, as lists; NaN and infinity as None (JSON has no such numbers:
    the browser's parser would refuse the whole document)."""
    rounded = np.round(array.astype(float), DECIMALS)
    finite = np.isfinite(rounded)
    if finite.all():
        return rounded.tolist()
    cells = rounded.astype(object)
    cells[~finite] = None
    return cells.tolist()


def encode_rows(rows: np.ndarray) -> str:
    """Rows of a 2-D array as the inside of a JSON array of arrays ("[..],[..]")."""
    return json.dumps(values(rows), separators=(",", ":"), allow_nan=False)[1:-1]


def encode_column(column: np.ndarray) -> str:
    return json.dumps(values(column), separators=(",", ":"), allow_nan=False)[1:-1]


def head_opening(document: dict[str, Any], key: str, opening: str) -> str:
    return head(document, key) + opening


def head(document: dict[str, Any], key: str) -> str:
    """The document's JSON up to the opening of its last member, `key`."""
    text = json.dumps({k: v for k, v in document.items() if k != key},
                      separators=(",", ":"))
    return (text[:-1] + "," if len(text) > 2 else "{") + json.dumps(key) + ":"


def encode_member(name: str, value: Any) -> str:  # noqa: ANN401
    """`,"name":value`: one more member of a JSON object."""
    return "," + json.dumps(name) + ":" + json.dumps(value, separators=(",", ":"))
