"""A paired watch's `device` text and the address it last connected from: kept on its
device row (migration 0010) by DeviceStore.find, on both backends, and given by
GET /api/devices; a device that never connected has neither, and text too long for the
row is refused naming the field.

The watch socket hands both to the store at each hello (server/api/watch_socket.py; the
Devices page test in tests/browser/test_devices.py connects a real watch); these tests
call the store as it does."""

from __future__ import annotations

import pytest
from alembic import command
from sqlalchemy import inspect

from server.db.devices import DeviceStore
from server.db.engine import alembic_config, make_engine, session_factory, upgrade


def test_the_device_text_and_address_are_kept_per_device(engine):
    devices = DeviceStore(session_factory(engine))
    token = devices.create("sim", "paired from the watch page")
    other = devices.create("sim", "")
    never = devices.create("sim", "never connected")
    assert devices.find(token, device="Galaxy Watch5 · Samsung Internet 23",
                        address="192.0.2.17") is not None
    devices.find(other, device="Pixel Watch · Chrome 120", address="2001:db8::7")
    # A later connection from elsewhere replaces the address; no device text keeps it.
    devices.find(other, address="198.51.100.4")
    devices.find(never[:-1] + "x")  # a wrong token changes nothing
    rows = {d["description"]: d for d in devices.all()}
    first = rows["paired from the watch page"]
    assert (first["device"], first["last_address"]) == (
        "Galaxy Watch5 · Samsung Internet 23", "192.0.2.17")
    second = rows[""]
    assert (second["device"], second["last_address"]) == (
        "Pixel Watch · Chrome 120", "198.51.100.4")
    untouched = rows["never connected"]
    assert (untouched["device"], untouched["last_address"], untouched["last_seen_at"]) == (
        None, None, None)


def test_text_too_long_for_the_row_is_refused_naming_the_field(engine):
    devices = DeviceStore(session_factory(engine))
    token = devices.create("sim", "")
    with pytest.raises(ValueError, match="device: at most 200 characters"):
        devices.find(token, device="w" * 201)
    with pytest.raises(ValueError, match="address: at most 64 characters"):
        devices.find(token, address="1" * 65)
    assert devices.all()[0]["last_seen_at"] is None  # refused before anything was written


def test_migration_0010_adds_the_columns_and_takes_them_away(database_url):
    upgrade(database_url)
    engine = make_engine(database_url)
    try:
        columns = {c["name"] for c in inspect(engine).get_columns("devices")}
        assert {"device", "last_address"} <= columns
        engine.dispose()
        command.downgrade(alembic_config(database_url), "0009")
        columns = {c["name"] for c in inspect(engine).get_columns("devices")}
        assert not {"device", "last_address"} & columns
        assert "description" in columns  # the rest of the table is kept
    finally:
        engine.dispose()


def test_the_devices_answer_names_each_watch_and_its_address(app_server):
    token = app_server.pair()
    engine = make_engine(f"sqlite:///{app_server.database.resolve()}")
    try:
        DeviceStore(session_factory(engine)).find(token, device="Apple Watch · Safari 17",
                                                  address="192.0.2.40")
    finally:
        engine.dispose()
    with app_server.client(admin=True) as api:
        listed = api.get("/api/devices").json()["devices"]
    assert len(listed) == 1
    assert listed[0]["device"] == "Apple Watch · Safari 17"
    assert listed[0]["last_address"] == "192.0.2.40"
    assert list(listed[0]) == ["id", "rig", "description", "created_at", "last_seen_at",
                               "revoked", "device", "last_address", "connected"]
