"""Experimenter sign-in and sign-out (/api/auth/...): a username and password give a
session cookie and a CSRF token.

Failures are rate limited per client address and per username, and an attempt counts as
a failure from before its password is checked until it turns out right: forty attempts
at once from one address get five checks, not forty. Checking a password is an argon2
hash (64 MiB, tens of milliseconds of a core), run in a worker thread and at most
HASH_SLOTS at a time; an attempt that finds no slot within HASH_WAIT seconds is turned
away with 503 and Retry-After, uncounted."""

from __future__ import annotations

import asyncio
import math
from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from pydantic import BaseModel, Field

from server.api.account_responses import Caller, SignedIn, SignedOut
from server.api.auth import SESSION_COOKIE, Principal, require_admin
from server.api.rest import app_state
from server.app import WristPilot
from server.limits import Attempt, Busy, ConcurrencyCap

router = APIRouter(prefix="/api/auth")
HASH_SLOTS = 2
HASH_WAIT = 3.0  # s
BUSY_RETRY_AFTER = 2  # s


def hash_slots(request: Request) -> ConcurrencyCap:
    """The app's one cap on concurrent password checks."""
    cap = getattr(request.app.state, "password_hash_slots", None)
    if cap is None:
        cap = request.app.state.password_hash_slots = ConcurrencyCap(HASH_SLOTS, HASH_WAIT)
    return cap


class SignInRequest(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


@router.post("/login", response_model=SignedIn, response_model_exclude_unset=True)
async def login(body: SignInRequest, request: Request, response: Response,
                state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    client = f"address:{request.client.host if request.client else 'unknown'}"
    user_key = f"user:{body.username.lower()}"
    attempt = state.login_limiter.attempt(client, user_key)
    if not isinstance(attempt, Attempt):
        raise HTTPException(429, detail="sign-in: too many failed attempts; wait "
                                        f"{math.ceil(attempt)} s",
                            headers={"Retry-After": str(math.ceil(attempt))})
    try:
        async with hash_slots(request).slot():
            result = await asyncio.to_thread(state.accounts.sign_in, body.username,
                                             body.password)
    except Busy:
        attempt.succeeded()  # never checked, so no failure
        raise HTTPException(503, detail="sign-in: busy checking other sign-ins; try again "
                                        f"in {BUSY_RETRY_AFTER} s",
                            headers={"Retry-After": str(BUSY_RETRY_AFTER)}) from None
    except Exception:
        attempt.succeeded()  # the database failed, not the password
        raise
    if result is None:
        raise HTTPException(401, detail="sign-in: wrong username or password")
    attempt.succeeded()
    token, signed_in = result
    max_age = int((signed_in.expires_at - datetime.now(UTC)).total_seconds())
    response.set_cookie(SESSION_COOKIE, token, max_age=max_age, httponly=True,
                        samesite="strict", secure=request.url.scheme == "https", path="/")
    return {"username": signed_in.username, "csrf_token": signed_in.csrf_token,
            "expires_at": signed_in.expires_at.isoformat()}


@router.post("/logout", response_model=SignedOut, response_model_exclude_unset=True)
async def logout(request: Request, response: Response,
                 state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    token = request.cookies.get(SESSION_COOKIE)
    if token:
        await asyncio.to_thread(state.accounts.sign_out, token)
    response.delete_cookie(SESSION_COOKIE, path="/", httponly=True, samesite="strict",
                           secure=request.url.scheme == "https")
    return {"signed_out": True}


@router.get("/me", response_model=Caller, response_model_exclude_unset=True)
async def me(principal: Annotated[Principal, Depends(require_admin)]) -> dict:
    """Who is signed in; a reloaded console gets its CSRF token back from here."""
    out: dict = {"name": principal.name, "via": principal.via}
    if principal.session is not None:
        out["csrf_token"] = principal.session.csrf_token
        out["expires_at"] = principal.session.expires_at.isoformat()
    return out
