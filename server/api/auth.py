"""Who may call the console's API: the admin token (`Authorization: Bearer <token>`, for
automation), or a signed-in experimenter (the session cookie, with the session's CSRF
token in the X-CSRF-Token header on every request that changes state).

The cookie is HttpOnly and SameSite=Strict (and Secure over HTTPS), so page scripts
cannot read it and other sites cannot send it; the CSRF header is the second lock, for
browsers that ignore SameSite.
"""

from __future__ import annotations

import asyncio
import secrets
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.app import WristPilot
from server.db.accounts import SignedIn

SESSION_COOKIE = "wristpilot_session"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})

_bearer = HTTPBearer(auto_error=False)


@dataclass(frozen=True)
class Principal:
    name: str  # "admin" for the token, else the username
    via: str  # "token" or "session"
    session: SignedIn | None = None


def is_admin_token(state: WristPilot, token: object) -> bool:
    if not isinstance(token, str):
        return False
    return secrets.compare_digest(token.encode(), state.config.admin_token.encode())


async def session_of(state: WristPilot, cookie: str | None) -> SignedIn | None:
    if not cookie or len(cookie) > 200:
        return None
    return await asyncio.to_thread(state.accounts.find_session, cookie)


def _unauthorized(detail: str) -> HTTPException:
    return HTTPException(status_code=401, detail=detail, headers={"WWW-Authenticate": "Bearer"})


async def require_admin(request: Request,
                        credentials: Annotated[HTTPAuthorizationCredentials | None,
                                               Depends(_bearer)]) -> Principal:
    state: WristPilot = request.app.state.wristpilot
    if credentials is not None:
        if not is_admin_token(state, credentials.credentials):
            raise _unauthorized("Authorization: wrong admin token (Bearer <token>)")
        principal = Principal("admin", "token")
    else:
        signed_in = await session_of(state, request.cookies.get(SESSION_COOKIE))
        if signed_in is None:
            raise _unauthorized("sign in first (or send Authorization: Bearer <admin token>)")
        if request.method not in SAFE_METHODS:
            sent = request.headers.get(CSRF_HEADER, "")
            if not secrets.compare_digest(sent.encode(), signed_in.csrf_token.encode()):
                raise HTTPException(status_code=403,
                                    detail=f"{CSRF_HEADER}: missing or wrong CSRF token")
        principal = Principal(signed_in.username, "session", signed_in)
    request.state.principal = principal
    return principal


def same_origin(origin: str | None, host: str | None) -> bool:
    """A browser's Origin header names this server (for cookie-authenticated WebSockets,
    which browsers open cross-site without asking)."""
    if not origin or not host:
        return False
    scheme, _, rest = origin.partition("://")
    return scheme in ("http", "https") and rest.lower() == host.lower()
