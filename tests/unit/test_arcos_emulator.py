"""The ARCOS emulator's three handshakes (tests/support/arcos_emulator.py) checked
byte for byte against the facts the driver's tests rest on (docs: the ARCOS manual and a
MobileSim-family simulator's observed behaviour): what each answers to the packets a
client sends, fed straight into its parser (no port, no thread)."""

from __future__ import annotations

import pytest

from tests.support.arcos_emulator import ArcosEmulator, packet

SYNC0 = bytes.fromhex("FA FB 03 00 00 00")
SYNC1 = bytes.fromhex("FA FB 03 01 00 01")
SYNC2 = bytes.fromhex("FA FB 03 02 00 02")
OPEN = bytes.fromhex("FA FB 03 01 00 01")  # the manual's bare form
CLOSE = bytes.fromhex("FA FB 03 02 00 02")
VEL_0 = bytes.fromhex("FA FB 06 0B 3B 00 00 0B 3B")
RVEL_0 = bytes.fromhex("FA FB 06 15 3B 00 00 15 3B")
IDENTITY = b"sim\x00Pioneer\x00p3at\x00"


def robot(mode: str, **kwargs) -> ArcosEmulator:
    emu = ArcosEmulator("tcp", name="sim", mode=mode, **kwargs)
    emu._new_session()  # what accepting a connection does
    return emu


def feed(emu: ArcosEmulator, data: bytes) -> bytes:
    """What the robot answers to data (its output buffer, then emptied)."""
    emu._inbuf += data
    emu._parse(0.0)
    out = bytes(emu._outbuf)
    emu._outbuf.clear()
    return out


def sync2_reply() -> bytes:
    return packet(b"\x02" + IDENTITY)


def test_strict_takes_a_vel_before_sync0_as_sync_number_11_and_derails():
    emu = robot("strict")
    out = feed(emu, VEL_0 + RVEL_0 + SYNC0)
    # Echoes 11 (then 21, then 0): the client waiting for a SYNC0 echo gets 11 first.
    assert out == bytes.fromhex("FA FB 03 0B 00 0B FA FB 03 15 00 15") + SYNC0
    assert emu.log[0] == ("out of sequence SYNC packet: got 11, expecting 0. Will send 11")
    assert emu.log[1] == ("out of sequence SYNC packet: got 21, expecting 12. Will send 21")
    # A client that retries the same way never gets further, and no SIP comes.
    for _ in range(3):
        assert feed(emu, VEL_0 + RVEL_0 + SYNC0)[:6] == bytes.fromhex("FA FB 03 0B 00 0B")
    assert emu.state != "open"


def test_strict_completes_a_bare_handshake_and_a_fresh_sync0_restarts_the_count():
    emu = robot("strict")
    feed(emu, VEL_0)  # derailed: expecting 12
    assert feed(emu, SYNC0) == SYNC0  # out of sequence, but the count restarts at 0
    assert feed(emu, SYNC1) == SYNC1
    assert feed(emu, SYNC2) == sync2_reply()
    assert emu.state == "ready"
    feed(emu, OPEN)
    assert emu.state == "open"


def test_strict_derails_on_a_pulse_between_the_syncs():
    emu = robot("strict")
    assert feed(emu, SYNC0) == SYNC0
    assert feed(emu, SYNC0) == SYNC0  # a PULSE (command 0) where SYNC1 was expected
    assert emu.log == ["out of sequence SYNC packet: got 0, expecting 1. Will send 0"]


def test_permissive_ignores_what_is_not_the_expected_sync():
    emu = robot("permissive")
    assert feed(emu, VEL_0 + RVEL_0 + SYNC0) == SYNC0
    assert feed(emu, SYNC1) == SYNC1
    assert feed(emu, SYNC2) == sync2_reply()
    assert emu.log == []


@pytest.mark.parametrize("mode", ["permissive", "strict"])
def test_a_fresh_robot_sends_nothing_until_spoken_to(mode):
    emu = robot(mode)
    assert emu.state == "sync0" and not emu.motors and (emu.vel_sp, emu.rvel_sp) == (0, 0)


def test_open_takes_sync0_as_a_pulse_and_resumes_the_old_set_points_until_close():
    emu = robot("open", leftover=(300, 20))
    assert emu.state == "open" and emu.motors and emu.watchdog_tripped
    assert feed(emu, SYNC0) == b""  # no echo: to an open robot it is a PULSE
    assert not emu.watchdog_tripped and (emu.vel_sp, emu.rvel_sp) == (300, 20)
    feed(emu, VEL_0 + RVEL_0 + CLOSE)
    assert emu.state == "sync0" and (emu.vel_sp, emu.rvel_sp) == (0, 0)
    assert feed(emu, SYNC0) == SYNC0  # closed: a handshake as on a fresh robot
