"""Experimenter sign-in and sign-out (/api/auth/...): a username and password give a
session cookie and a CSRF token. Failures are rate limited per client address and per
username."""

from __future__ import annotations

import asyncio
import math
from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from pydantic import BaseModel, Field

from server.api.auth import SESSION_COOKIE, Principal, require_admin
from server.api.rest import app_state
from server.app import WristPilot

router = APIRouter(prefix="/api/auth")


class SignInRequest(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


@router.post("/login")
async def login(body: SignInRequest, request: Request, response: Response,
                state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    client = f"address:{request.client.host if request.client else 'unknown'}"
    user_key = f"user:{body.username.lower()}"
    wait = state.login_limiter.blocked(client, user_key)
    if wait > 0:
        raise HTTPException(429, detail="sign-in: too many failed attempts; wait "
                                        f"{math.ceil(wait)} s",
                            headers={"Retry-After": str(math.ceil(wait))})
    result = await asyncio.to_thread(state.accounts.sign_in, body.username, body.password)
    if result is None:
        state.login_limiter.fail(client, user_key)
        raise HTTPException(401, detail="sign-in: wrong username or password")
    token, signed_in = result
    max_age = int((signed_in.expires_at - datetime.now(UTC)).total_seconds())
    response.set_cookie(SESSION_COOKIE, token, max_age=max_age, httponly=True,
                        samesite="strict", secure=request.url.scheme == "https", path="/")
    return {"username": signed_in.username, "csrf_token": signed_in.csrf_token,
            "expires_at": signed_in.expires_at.isoformat()}


@router.post("/logout")
async def logout(request: Request, response: Response,
                 state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    token = request.cookies.get(SESSION_COOKIE)
    if token:
        await asyncio.to_thread(state.accounts.sign_out, token)
    response.delete_cookie(SESSION_COOKIE, path="/", httponly=True, samesite="strict",
                           secure=request.url.scheme == "https")
    return {"signed_out": True}


@router.get("/me")
async def me(principal: Annotated[Principal, Depends(require_admin)]) -> dict:
    """Who is signed in; a reloaded console gets its CSRF token back from here."""
    out: dict = {"name": principal.name, "via": principal.via}
    if principal.session is not None:
        out["csrf_token"] = principal.session.csrf_token
        out["expires_at"] = principal.session.expires_at.isoformat()
    return out
