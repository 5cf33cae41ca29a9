"""Admin authentication: `Authorization: Bearer <admin token>` for the console's API."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.api.state import AppState

_bearer = HTTPBearer(auto_error=False)


def is_admin_token(state: AppState, token: object) -> bool:
    if not isinstance(token, str):
        return False
    return secrets.compare_digest(token.encode(), state.config.admin_token.encode())


def require_admin(request: Request,
                  credentials: Annotated[HTTPAuthorizationCredentials | None,
                                         Depends(_bearer)]) -> None:
    token = credentials.credentials if credentials else None
    if not is_admin_token(request.app.state.wristpilot, token):
        raise HTTPException(status_code=401, detail="Authorization: missing or wrong admin "
                                                    "token (Bearer <token>)",
                            headers={"WWW-Authenticate": "Bearer"})
