"""SQLite and PostgreSQL as backends: the migrations up, down and up again, the stores
giving the same results on both, foreign keys enforced, and the CLI and the server
running on a PostgreSQL URL as a user would write it.

Every test that takes `database_url` runs once per backend (tests/conftest.py).
"""

from __future__ import annotations

import subprocess
import sys
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Engine, delete, func, inspect, select, text
from sqlalchemy.exc import IntegrityError

from server.db.engine import alembic_config, make_engine, normalize_url, session_factory, upgrade
from server.db.models import Base, Device, Epoch, GestureLog, Recording
from server.recognition.datasets import parse_recordings_csv
from server.recognition.epochs import propose_epochs
from server.recognition.synthetic import synth_stream
from server.training.recordings import RecordingError, RecordingNotFound, RecordingStore
from server.training.template_sets import TemplateSetStore
from tests.support.postgres import PostgresCluster
from tests.support.server import ServerProcess

TABLES_0001_0003 = {"devices", "gesture_log", "recordings", "epochs", "template_sets"}
RATE_HZ = 50.0
PERFORMED = [("up", 1.0), ("down", 3.0), ("up", 5.0), ("down", 7.0), ("up", 9.0),
             ("down", 11.0)]


def head(url: str) -> str:
    return ScriptDirectory.from_config(alembic_config(url)).get_current_head()


def current(engine: Engine) -> str | None:
    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def tables(engine: Engine) -> set[str]:
    return set(inspect(engine).get_table_names()) - {"alembic_version"}


def test_urls_without_a_driver_get_the_shipped_one():
    assert normalize_url("postgresql://u:p%40ss@db:5432/w") == \
        "postgresql+psycopg://u:p%40ss@db:5432/w"
    assert normalize_url("postgres://u@db/w?sslmode=require") == \
        "postgresql+psycopg://u@db/w?sslmode=require"
    assert normalize_url("PostgreSQL://u@db/w") == "postgresql+psycopg://u@db/w"
    for unchanged in ("postgresql+psycopg://u@db/w", "postgresql+psycopg2://u@db/w",
                      "sqlite:////tmp/x.db", "mysql+pymysql://u@db/w"):
        assert normalize_url(unchanged) == unchanged


def test_migrations_go_up_down_and_up_again_and_match_the_models(database_url):
    engine = make_engine(database_url)
    try:
        upgrade(database_url)
        assert current(engine) == head(database_url)
        assert tables(engine) >= TABLES_0001_0003
        with engine.connect() as connection:
            # Types, nullability, indexes and foreign keys as the models declare them.
            assert compare_metadata(MigrationContext.configure(connection),
                                    Base.metadata) == []
        engine.dispose()  # PostgreSQL: no open transaction may hold the tables
        command.downgrade(alembic_config(database_url), "base")
        assert current(engine) is None
        assert tables(engine) == set()
        engine.dispose()
        upgrade(database_url)
        assert current(engine) == head(database_url)
        assert tables(engine) >= TABLES_0001_0003
    finally:
        engine.dispose()


def test_foreign_keys_are_enforced(engine):
    sessions = session_factory(engine)
    with pytest.raises(IntegrityError), sessions.begin() as session:
        session.add(Epoch(recording_id=4242, index=0, gesture="up", start_ms=0.0,
                          end_ms=1.0, status="proposed", found=True))
    with pytest.raises(IntegrityError), sessions.begin() as session:
        session.add(GestureLog(rig="sim", device_id=4242, gesture="up", score=0.9,
                               action="none", mode_after="autonomous"))
    with sessions.begin() as session:
        assert session.scalar(select(func.count(Epoch.id))) == 0
        recording = Recording(rig="sim", participant=None, hand="right", gestures=["up"],
                              repetitions=1, period_s=2.0, status="complete", samples=b"",
                              prompts=[], epochs=[Epoch(index=0, gesture="up", start_ms=0.0,
                                                        end_ms=1.0, status="proposed",
                                                        found=True)])
        session.add(recording)
    # ON DELETE CASCADE is the database's doing: a bulk delete bypasses the ORM.
    with sessions.begin() as session:
        session.execute(delete(Recording))
    with sessions.begin() as session:
        assert session.scalar(select(func.count(Epoch.id))) == 0


def exercise_stores(url: str) -> dict:
    """Everything the two stores return along one session's work, on a fresh database:
    record, propose and edit epochs, export and import, build, activate, look up."""
    upgrade(url)
    engine = make_engine(url)
    try:
        sessions = session_factory(engine)
        recordings, template_sets = RecordingStore(sessions), TemplateSetStore(sessions)
        out: dict = {}
        recording_id = recordings.create("sim", "P01", "right", ["up", "down"], 3, 2.0)
        stream = synth_stream(13.0, "rest", PERFORMED, RATE_HZ, rng=np.random.default_rng(5))
        times = np.arange(len(stream)) * 1000.0 / RATE_HZ
        samples = np.column_stack([times, stream])
        prompts = [[name, at * 1000.0 - 300.0] for name, at in PERFORMED]
        recordings.save_progress(recording_id, samples[:100], prompts[:1])
        out["in_progress"] = recordings.get(recording_id, with_samples=False)
        proposals = propose_epochs(times, stream, [tuple(p) for p in prompts], RATE_HZ)
        recordings.save_progress(recording_id, samples, prompts, "complete", proposals)
        out["complete"] = recordings.get(recording_id)
        epochs = out["complete"]["epochs"]
        changes = [{"id": e["id"], "status": "accepted"} for e in epochs]
        changes[0]["end_ms"] = epochs[0]["end_ms"] + 40.0
        with pytest.raises(RecordingError, match=r"epochs\[1\]"):
            recordings.update_epochs(recording_id, [changes[0], {"id": epochs[1]["id"],
                                                                 "start_ms": 5.0,
                                                                 "end_ms": 1.0}])
        out["unchanged"] = recordings.get(recording_id, with_samples=False)["epochs"]
        out["edited"] = recordings.update_epochs(recording_id, changes)
        out["csv"] = recordings.export_csv(recording_id)
        out["imported_id"] = recordings.import_csv(out["csv"], "sim", None)
        out["imported"] = recordings.get(out["imported_id"])
        out["recordings"] = recordings.all()
        with pytest.raises(RecordingNotFound):
            recordings.get(4242)
        with pytest.raises(RecordingNotFound):
            template_sets.build([4242], "P01")
        out["built"] = template_sets.build([recording_id], "P01")
        out["shared"] = template_sets.build([out["imported_id"]], None)
        out["none_active"] = template_sets.active_sets("P01", "right")
        out["activated"] = template_sets.activate(out["built"]["id"])
        out["activated_shared"] = template_sets.activate(out["shared"]["id"])
        out["template_sets"] = template_sets.all()
        for who in ("P01", "P99", None):
            out[f"active_{who}"] = [(s.who, s.id, s.templates)
                                    for s in template_sets.active_sets(who, "right")]
        out["active_left"] = template_sets.active_sets("P01", "left")
        return out
    finally:
        engine.dispose()


def without_created_at(value):
    if isinstance(value, dict):
        return {k: without_created_at(v) for k, v in value.items() if k != "created_at"}
    if isinstance(value, list):
        return [without_created_at(v) for v in value]
    return value


def test_the_stores_work_on_each_backend(database_url):
    out = exercise_stores(database_url)
    assert out["in_progress"]["status"] == "recording" and out["in_progress"]["samples"] == 100
    assert out["in_progress"]["epochs"] == []
    complete = out["complete"]
    assert complete["status"] == "complete" and complete["participant"] == "P01"
    assert complete["gestures"] == ["up", "down"] and complete["period_s"] == 2.0
    assert complete["samples"] == 650 and len(complete["data"]) == 650
    assert [e["gesture"] for e in complete["epochs"]] == [name for name, _ in PERFORMED]
    assert all(e["found"] is True and e["status"] == "proposed" for e in complete["epochs"])
    assert [e["index"] for e in complete["epochs"]] == list(range(6))
    assert all(e["status"] == "proposed" for e in out["unchanged"])  # refused as a whole
    edited = out["edited"]["epochs"]
    assert all(e["status"] == "accepted" for e in edited)
    assert edited[0]["end_ms"] == complete["epochs"][0]["end_ms"] + 40.0
    examples = parse_recordings_csv(out["csv"])
    assert [label for _, label, _ in examples] == [name for name, _ in PERFORMED]
    imported = out["imported"]
    assert imported["status"] == "imported" and imported["participant"] is None
    assert [e["status"] for e in imported["epochs"]] == ["accepted"] * 6
    assert [r["id"] for r in out["recordings"]] == [out["imported_id"], 1]
    assert [r["epochs"] for r in out["recordings"]] == [6, 6]
    built = out["built"]
    assert built["active"] is False and built["recordings"] == [1]
    assert sorted(built["gestures"]) == ["down", "up"]
    assert built["report"]["loo_accuracy"] == 1.0
    assert out["none_active"] == []
    assert out["activated"]["active"] is True
    assert [(s["id"], s["active"]) for s in out["template_sets"]] == [
        (out["shared"]["id"], True), (built["id"], True)]
    # The participant's set first, then the shared one: the rig's order of trying them.
    built_id, shared_id = out["built"]["id"], out["shared"]["id"]
    assert [(who, set_id) for who, set_id, _ in out["active_P01"]] == [
        ("participant", built_id), ("shared", shared_id)]
    assert sorted(t["name"] for t in out["active_P01"][0][2]) == ["down", "up"]
    assert [(who, set_id) for who, set_id, _ in out["active_P99"]] == [("shared", shared_id)]
    assert out["active_None"] == out["active_P99"]
    assert out["active_left"] == []
    for created in [complete["created_at"], built["created_at"]]:
        moment = datetime.fromisoformat(created)
        # The PostgreSQL cluster's own time zone is not UTC (tests/support/postgres.py).
        if moment.tzinfo is not None:
            assert moment.utcoffset() == timedelta(0)
            assert abs(datetime.now(UTC) - moment) < timedelta(minutes=5)


def test_both_backends_return_exactly_the_same(tmp_path, postgres_cluster: PostgresCluster):
    on_sqlite = exercise_stores(f"sqlite:///{tmp_path / 'same.db'}")
    name = "same_results"
    url = postgres_cluster.create_database(name)
    try:
        on_postgresql = exercise_stores(url)
    finally:
        postgres_cluster.drop_database(name)
    assert without_created_at(on_postgresql) == without_created_at(on_sqlite)


def test_cli_db_upgrade_on_the_given_url(database_url, tmp_path):
    for _ in range(2):  # and a second time, with nothing left to do
        result = subprocess.run([sys.executable, "-m", "server.cli", "db", "upgrade",
                                 "--data-dir", str(tmp_path / "data"), "--database-url",
                                 database_url], capture_output=True, text=True,
                                stdin=subprocess.DEVNULL, timeout=120)
        assert result.returncode == 0, result.stderr
        assert "database is up to date" in result.stdout
    engine = make_engine(database_url)
    try:
        assert current(engine) == head(database_url)
        assert tables(engine) >= TABLES_0001_0003
    finally:
        engine.dispose()
    assert not (tmp_path / "data" / "wristpilot.db").exists()  # not the default database


def test_cli_db_upgrade_accepts_postgres_scheme(postgres_cluster: PostgresCluster, tmp_path):
    name = "postgres_scheme"
    url = postgres_cluster.create_database(name).replace("postgresql://", "postgres://")
    try:
        result = subprocess.run([sys.executable, "-m", "server.cli", "db", "upgrade",
                                 "--data-dir", str(tmp_path / "data"), "--database-url",
                                 url], capture_output=True, text=True,
                                stdin=subprocess.DEVNULL, timeout=120)
        assert result.returncode == 0, result.stderr
        engine = make_engine(url)
        try:
            assert current(engine) == head(url)
        finally:
            engine.dispose()
    finally:
        postgres_cluster.drop_database(name)


def test_serve_on_the_given_database(database_url, tmp_path):
    data = tmp_path / "data"
    server = ServerProcess(data, extra_args=["--database-url", database_url]).start()
    try:
        with server.client() as client:
            assert client.get("/api/health").status_code == 200
        server.pair()  # a device row written through the server
    finally:
        code = server.stop()
    assert code == 0, server.log()
    engine = make_engine(database_url)
    try:
        assert current(engine) == head(database_url)
        with engine.connect() as connection:
            assert connection.scalar(select(func.count(Device.id))) == 1
            if engine.dialect.name == "postgresql":
                assert connection.scalar(text("SELECT current_database()")) == \
                    database_url.rsplit("/", 1)[1]
    finally:
        engine.dispose()
    assert not (data / "wristpilot.db").exists()  # not the default database
