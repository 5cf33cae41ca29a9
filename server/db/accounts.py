"""Experimenter accounts and console sessions in the database.

Passwords are hashed with argon2id (argon2-cffi's defaults, RFC 9106's second
recommended profile); a wrong username costs the same hash as a wrong password, so
timing does not tell which usernames exist. Session and CSRF tokens are random; only the
session token's SHA-256 is stored. Synchronous; callers run it in a worker thread.
"""

from __future__ import annotations

import hashlib
import re
import secrets
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import delete, select
from sqlalchemy.orm import Session, sessionmaker

from server.db.models import ConsoleSession, User

USERNAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{1,63}$")
MIN_PASSWORD = 10
SESSION_LIFETIME = timedelta(hours=12)

_hasher = PasswordHasher()
_DUMMY_HASH = _hasher.hash("not a password anyone has")


class AccountError(ValueError):
    """A bad username or password choice; the message says which."""


@dataclass(frozen=True)
class SignedIn:
    user_id: int
    username: str
    csrf_token: str
    expires_at: datetime


def _token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass
class AccountStore:
    sessions: sessionmaker[Session]

    def add_user(self, username: str, password: str) -> int:
        if not USERNAME.match(username):
            raise AccountError(f"username: {username!r} must be 2 to 64 letters, digits, "
                               ". _ or -, starting with a letter or digit")
        if len(password) < MIN_PASSWORD:
            raise AccountError(f"password: at least {MIN_PASSWORD} characters")
        with self.sessions.begin() as session:
            if session.scalar(select(User.id).where(User.username == username)) is not None:
                raise AccountError(f"username: {username!r} exists already")
            user = User(username=username, password_hash=_hasher.hash(password))
            session.add(user)
            session.flush()
            return user.id

    def set_password(self, username: str, password: str) -> None:
        if len(password) < MIN_PASSWORD:
            raise AccountError(f"password: at least {MIN_PASSWORD} characters")
        with self.sessions.begin() as session:
            user = session.scalar(select(User).where(User.username == username))
            if user is None:
                raise AccountError(f"username: no user called {username!r}")
            user.password_hash = _hasher.hash(password)
            # A new password signs out every console of that user.
            session.execute(delete(ConsoleSession).where(ConsoleSession.user_id == user.id))

    def disable(self, username: str) -> None:
        with self.sessions.begin() as session:
            user = session.scalar(select(User).where(User.username == username))
            if user is None:
                raise AccountError(f"username: no user called {username!r}")
            user.disabled = True
            session.execute(delete(ConsoleSession).where(ConsoleSession.user_id == user.id))

    def list_users(self) -> list[dict]:
        with self.sessions.begin() as session:
            return [{"username": u.username, "created_at": u.created_at.isoformat(),
                     "disabled": u.disabled}
                    for u in session.scalars(select(User).order_by(User.username))]

    def sign_in(self, username: str, password: str) -> tuple[str, SignedIn] | None:
        """(session token, session) for the right password of an enabled user."""
        with self.sessions.begin() as session:
            user = session.scalar(select(User).where(User.username == username))
            stored = user.password_hash if user is not None else _DUMMY_HASH
            try:
                _hasher.verify(stored, password)
            except (VerificationError, InvalidHashError):
                return None
            if user is None or user.disabled:
                return None
            if _hasher.check_needs_rehash(user.password_hash):
                user.password_hash = _hasher.hash(password)
            token, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
            expires = datetime.now(UTC) + SESSION_LIFETIME
            session.add(ConsoleSession(token_hash=_token_hash(token), user_id=user.id,
                                       csrf_token=csrf, expires_at=expires))
            # Expired sessions of anyone are swept on each sign-in.
            session.execute(delete(ConsoleSession)
                            .where(ConsoleSession.expires_at < datetime.now(UTC)))
            return token, SignedIn(user.id, user.username, csrf, expires)

    def find_session(self, token: str) -> SignedIn | None:
        with self.sessions.begin() as session:
            row = session.execute(
                select(ConsoleSession, User).join(User)
                .where(ConsoleSession.token_hash == _token_hash(token))).first()
            if row is None:
                return None
            console, user = row
            if user.disabled or console.expires_at <= datetime.now(UTC):
                return None
            return SignedIn(user.id, user.username, console.csrf_token, console.expires_at)

    def sign_out(self, token: str) -> None:
        with self.sessions.begin() as session:
            session.execute(delete(ConsoleSession)
                            .where(ConsoleSession.token_hash == _token_hash(token)))
