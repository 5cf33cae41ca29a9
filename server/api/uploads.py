"""Uploaded files (CSV imports) read from a request body: bounded in size, UTF-8."""

from __future__ import annotations

from fastapi import HTTPException, Request

MAX_UPLOAD_BYTES = 20 * 1024 * 1024


async def read_text_body(request: Request, limit: int = MAX_UPLOAD_BYTES) -> str:
    """The body as text; 413 when over the limit, 422 when not UTF-8. A byte-order mark
    (spreadsheets write one) is dropped."""
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > limit:
            raise HTTPException(413, detail=f"body: over {limit // 2**20} MiB")
    try:
        return body.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise HTTPException(422, detail="body: not UTF-8 text") from None
