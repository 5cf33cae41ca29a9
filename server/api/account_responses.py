"""Response models of the experimenter's sign-in routes (signin.py): signing in and
out, and who is signed in."""

from __future__ import annotations

from pydantic import BaseModel, Field


class SignedIn(BaseModel):
    username: str
    csrf_token: str = Field(description="send it back in the X-CSRF-Token header with "
                                        "every request that changes something")
    expires_at: str = Field(description="when the session ends, ISO 8601, UTC")


class SignedOut(BaseModel):
    signed_out: bool


class Caller(BaseModel):
    """Who is calling: a signed-in account, or the admin token."""

    name: str = Field(description='the account\'s name; "admin" for the admin token')
    via: str = Field(description="how the caller is signed in: session or token")
    csrf_token: str | None = Field(default=None, description="a session's CSRF token "
                                                             "(only for a session)")
    expires_at: str | None = Field(default=None, description="when the session ends, ISO "
                                                             "8601, UTC (only for a "
                                                             "session)")
