"""The database: engine, sessions, and Alembic migrations applied from code.

SQLite in the data directory by default (WAL mode, so a reader never blocks the
writer); any SQLAlchemy URL with --database-url. The data directory is private to the
user who runs the server (0700) and an SQLite database file is created 0600: it holds
participants' names and password hashes. SQLite and PostgreSQL are the tested
backends: `postgresql://` and `postgres://` URLs go to the psycopg (3) driver, which is
installed with the server. Migrations live in server/db/migrations/ and ship in the package.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine, create_engine, event, inspect, make_url
from sqlalchemy.orm import Session, sessionmaker

MIGRATIONS = Path(str(resources.files("server.db"))) / "migrations"


DATA_DIR_MODE = 0o700
PRIVATE_FILE_MODE = 0o600


def ensure_data_dir(data_dir: Path) -> Path:
    """The data directory, created 0700 (the mode given to mkdir, so it is never open to
    others, whatever the umask); one made before with a looser mode (an older version,
    or a plain mkdir) is closed to group and others."""
    data_dir.mkdir(mode=DATA_DIR_MODE, parents=True, exist_ok=True)
    mode = data_dir.stat().st_mode & 0o777
    if mode & 0o077:
        data_dir.chmod(mode & DATA_DIR_MODE)
    return data_dir


def create_private_file(path: Path) -> None:
    """An empty file readable by its owner only, created so (os.open with the mode), if
    it does not exist; an existing one open to others is closed to them."""
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, PRIVATE_FILE_MODE))
    except FileExistsError:
        mode = path.stat().st_mode & 0o777
        if mode & 0o077:
            path.chmod(mode & PRIVATE_FILE_MODE)


def _private_sqlite_file(url: str) -> None:
    """An SQLite URL's database file, created 0600 before SQLite opens it: SQLite would
    create it with the umask's mode (0644, readable by every local user). Its -wal and
    -shm files take the database file's mode."""
    parsed = make_url(normalize_url(url))
    database = parsed.database
    if (parsed.get_backend_name() == "sqlite" and database and database != ":memory:"
            and not database.startswith("file:")):
        create_private_file(Path(database))


def default_url(data_dir: Path) -> str:
    """The SQLite database in the data directory (made private: see ensure_data_dir)."""
    ensure_data_dir(data_dir)
    return f"sqlite:///{(data_dir / 'wristpilot.db').resolve()}"


# The driver we ship for each scheme users write without one.
DRIVER_SCHEMES = {"postgresql": "postgresql+psycopg", "postgres": "postgresql+psycopg"}


def normalize_url(url: str) -> str:
    """The URL with the shipped driver named: postgresql:// and postgres:// become
    postgresql+psycopg:// (SQLAlchemy would otherwise look for psycopg2, and refuses
    postgres:// altogether); any other URL is returned unchanged."""
    scheme, sep, rest = url.partition("://")
    if sep and scheme.lower() in DRIVER_SCHEMES:
        return f"{DRIVER_SCHEMES[scheme.lower()]}://{rest}"
    return url


def make_engine(url: str) -> Engine:
    url = normalize_url(url)
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"check_same_thread": False})
        _private_sqlite_file(url)

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_connection, _record) -> None:  # noqa: ANN001
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA synchronous=FULL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.close()

        return engine
    engine = create_engine(url, pool_pre_ping=True)
    if engine.dialect.name == "postgresql":

        # Timestamps come back in the session's time zone, which is the server's setting;
        # UTC makes what the API returns independent of how the server was set up.
        @event.listens_for(engine, "connect")
        def _postgresql_session(dbapi_connection, _record) -> None:  # noqa: ANN001
            autocommit = dbapi_connection.autocommit
            dbapi_connection.autocommit = True
            cursor = dbapi_connection.cursor()
            cursor.execute("SET TIME ZONE 'UTC'")
            cursor.close()
            dbapi_connection.autocommit = autocommit

    return engine


def alembic_config(url: str) -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    config.set_main_option("sqlalchemy.url", normalize_url(url).replace("%", "%%"))
    return config


def upgrade(url: str) -> None:
    """Apply every pending migration."""
    _private_sqlite_file(url)
    command.upgrade(alembic_config(url), "head")


class TextError(ValueError):
    """Text the database cannot keep as given; the message names the field (HTTP 422)."""


def _refuse_nul_characters(session: Session, _context: object, _instances: object) -> None:
    """PostgreSQL refuses text holding a NUL character (a failed request, after the
    change was half made), where SQLite keeps it: both refuse it here, before anything
    is written, naming the field."""
    for row in (*session.new, *session.dirty):
        state = inspect(row)
        for attribute in state.mapper.column_attrs:
            value = state.dict.get(attribute.key)
            if isinstance(value, str) and "\x00" in value:
                raise TextError(f"{attribute.key}: text may not contain the NUL character "
                                "(\\x00)")


def session_factory(engine: Engine) -> sessionmaker[Session]:
    sessions = sessionmaker(engine, expire_on_commit=False)
    event.listen(sessions, "before_flush", _refuse_nul_characters)
    return sessions
