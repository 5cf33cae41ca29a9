"""The ARCOS codec (server/robots/arcos.py): packets byte-exact against the worked
examples of docs/p2os.md, the resynchronising parser, SIP decoding, the subclass
factors and the odometry's wrap-around accumulation."""

import math
import random
import struct

import pytest

from server.robots import arcos


def hexbytes(text: str) -> bytes:
    return bytes.fromhex(text)


@pytest.mark.parametrize(("packet", "expected"), [
    (arcos.enable(True), "FA FB 06 04 3B 01 00 05 3B"),
    (arcos.vel(0.3), "FA FB 06 0B 3B 2C 01 37 3C"),
    (arcos.rvel(math.radians(20.0)), "FA FB 06 15 3B 14 00 29 3B"),
    (arcos.STOP_PACKET, "FA FB 03 1D 00 1D"),
    (arcos.E_STOP_PACKET, "FA FB 03 37 00 37"),
    (arcos.setv(0.4), "FA FB 06 06 3B 90 01 96 3C"),
    (arcos.SYNC0_PACKET, "FA FB 03 00 00 00"),
    (arcos.SYNC1_PACKET, "FA FB 03 01 00 01"),
    (arcos.SYNC2_PACKET, "FA FB 03 02 00 02"),
    (arcos.PULSE_PACKET, "FA FB 03 00 00 00"),
    (arcos.OPEN_PACKET, "FA FB 03 01 00 01"),
    (arcos.CLOSE_PACKET, "FA FB 03 02 00 02"),
    (arcos.command(arcos.OPEN, 1), "FA FB 06 01 3B 01 00 02 3B"),
])
def test_packets_match_the_worked_examples(packet, expected):
    assert packet == hexbytes(expected)


def test_negative_arguments_are_type_0x1b_and_the_magnitude():
    packet = arcos.vel(-0.3)
    assert packet[:7] == hexbytes("FA FB 06 0B 1B 2C 01")
    assert packet[-2:] == arcos.checksum(packet[3:-2]).to_bytes(2, "big")
    assert arcos.decode_command(packet[3:-2]) == (arcos.VEL, -300)
    assert arcos.decode_command(arcos.rvel(math.radians(-20.0))[3:-2]) == (arcos.RVEL, -20)


def test_arguments_are_clamped_to_the_protocol_range():
    assert arcos.decode_command(arcos.vel(100.0)[3:-2]) == (arcos.VEL, 32767)
    assert arcos.decode_command(arcos.vel(-100.0)[3:-2]) == (arcos.VEL, -32767)


def test_checksum_of_odd_and_even_lengths():
    assert arcos.checksum(b"\x37") == 0x37
    assert arcos.checksum(b"\x0b\x3b\x2c\x01") == 0x373C
    # 16-bit wrap: FFFF + 0002 = 0001
    assert arcos.checksum(b"\xff\xff\x00\x02") == 0x0001


def test_seta_and_setra_signs_select_acceleration_or_deceleration():
    assert arcos.decode_command(arcos.seta(1.0)[3:-2]) == (arcos.SETA, 1000)
    assert arcos.decode_command(arcos.seta(-2.0)[3:-2]) == (arcos.SETA, -2000)
    assert arcos.decode_command(arcos.setra(math.radians(-90))[3:-2]) == (arcos.SETRA, -90)
    assert arcos.decode_command(arcos.setrv(math.radians(100))[3:-2]) == (arcos.SETRV, 100)


# The parser -------------------------------------------------------------------------


def sip_body(x=0, y=0, th=0, left=0, right=0, battery=125, stall=0, flags=1, sonar=(),
             extra=bytes(5), moving=False) -> bytes:
    body = bytes([0x33 if moving else 0x32])
    body += struct.pack("<HHhhhB", x, y, th, left, right, battery)
    body += struct.pack("<HHH", stall, 0, flags) + bytes([0, len(sonar)])
    for number, rng in sonar:
        body += bytes([number]) + struct.pack("<H", rng)
    return body + extra


def test_parser_splits_a_stream_fed_one_byte_at_a_time():
    stream = arcos.frame(sip_body(x=5)) + arcos.SYNC0_PACKET + arcos.frame(sip_body(x=6))
    parser = arcos.PacketParser()
    out = []
    for b in stream:
        out += parser.feed(bytes([b]))
    assert [o[0] for o in out] == [0x32, 0x00, 0x32]
    assert arcos.decode_sip(out[2]).x == 6


def test_parser_skips_garbage_and_bad_checksums_and_finds_the_next_packet():
    good = arcos.frame(sip_body(x=42))
    bad = bytearray(arcos.frame(sip_body(x=9999)))
    bad[-1] ^= 0xFF
    stream = b"\x00\xfa\x13\xfa\xfb" + bytes(bad) + b"noise\xfa" + good
    parser = arcos.PacketParser()
    out = parser.feed(stream)
    assert len(out) == 1 and arcos.decode_sip(out[0]).x == 42
    assert parser.bad_checksums >= 1


def test_parser_recovers_from_a_truncated_packet_and_from_impossible_lengths():
    good = arcos.frame(sip_body(x=7))
    truncated = arcos.frame(sip_body(x=1))[:12]
    for prefix in (truncated, b"\xfa\xfb\x01", b"\xfa\xfb\x02\x00", b"\xfa\xfb\xff" + bytes(30)):
        parser = arcos.PacketParser()
        out = parser.feed(prefix + good + good)
        assert [arcos.decode_sip(o).x for o in out][-1] == 7, prefix
        assert len(out) >= 1


def test_parser_survives_a_flood_of_random_bytes_with_packets_inside():
    rng = random.Random(4)
    good = arcos.frame(sip_body(x=123))
    chunks = []
    for _ in range(200):
        chunks.append(bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 600))))
        chunks.append(good)
    parser = arcos.PacketParser()
    found = []
    stream = b"".join(chunks)
    for i in range(0, len(stream), 997):
        found += parser.feed(stream[i: i + 997])
        assert len(parser.buffer) <= 3 + arcos.MAX_N
    sips = [arcos.decode_sip(b) for b in found if b[:1] == b"\x32"]
    # Random bytes may hide a packet in a false header's span only rarely.
    assert sum(s.x == 123 for s in sips) >= 195


# SIPs -------------------------------------------------------------------------------


def test_sip_fields_decode():
    stall = 0x0001 | (1 << 3) | 0x0100 | (1 << (8 + 2)) | (1 << (8 + 7))
    flags = 0x0001 | 0x0020 | 0x0040
    body = sip_body(x=0x8000 | 100, y=200, th=-5, left=-120, right=340, battery=131,
                    stall=stall, flags=flags, sonar=((0, 1500), (3, 220)), moving=True)
    sip = arcos.decode_sip(body)
    assert sip.moving is True
    assert sip.x == 100  # the top bit is not part of the 15-bit counter
    assert (sip.y, sip.heading, sip.left_velocity, sip.right_velocity) == (200, -5, -120, 340)
    assert sip.battery == pytest.approx(13.1)
    assert sip.left_stalled and sip.right_stalled
    assert sip.rear_bumpers == [3]
    assert sip.front_bumpers == [2, 7]
    assert sip.motors_enabled and sip.stop_button and sip.estall
    assert sip.sonar == ((0, 1500), (3, 220))
    assert sip.extra == bytes(5)
    left, right = arcos.wheel_velocities(sip, arcos.PARAMS["p3at"])
    assert (left, right) == (pytest.approx(-0.12), pytest.approx(0.34))


def test_sip_flags_clear():
    sip = arcos.decode_sip(sip_body(flags=0))
    assert not sip.motors_enabled and not sip.stop_button
    assert not sip.left_stalled and sip.front_bumpers == [] and sip.rear_bumpers == []


@pytest.mark.parametrize("body", [
    b"\x32",
    sip_body()[:19],
    sip_body(sonar=((1, 2), (3, 4)))[:24],  # announces two readings, holds one
    b"\x20" + bytes(30),  # not a standard SIP
])
def test_short_or_foreign_sips_are_refused(body):
    with pytest.raises(arcos.ArcosError):
        arcos.decode_sip(body)


def test_optional_fields_are_kept_when_present():
    sip = arcos.decode_sip(sip_body(extra=bytes(5) + b"\x7e\x04\x01"))
    assert sip.extra.endswith(b"\x7e\x04\x01")


# SYNC2 and parameters -----------------------------------------------------------------


def test_sync2_reply_names_the_robot():
    identity = arcos.parse_sync2(b"\x02MyRobot\x00Pioneer\x00p3at-sh\x00")
    assert identity == arcos.RobotIdentity("MyRobot", "Pioneer", "p3at-sh")


def test_sync2_reply_with_missing_strings_or_junk_does_not_fail():
    assert arcos.parse_sync2(b"\x02abc").subclass == ""
    identity = arcos.parse_sync2(b"\x02\xff\xfe\x00Pioneer")
    assert identity.robot_class == "Pioneer" and identity.subclass == ""
    with pytest.raises(arcos.ArcosError):
        arcos.parse_sync2(b"\x00")


def test_subclass_selects_the_distance_factor_and_unknown_falls_back_with_a_note():
    p3at, note = arcos.params_for("p3at")
    assert p3at.dist_conv == 0.465 and note is None
    sh, note = arcos.params_for("P3AT-SH")
    assert sh.dist_conv == 1.0 and note is None
    assert p3at.angle_conv == pytest.approx(0.001534, abs=1e-6)
    default, note = arcos.params_for("p9zz")
    assert default is arcos.DEFAULT_PARAMS and default.dist_conv == 1.0
    assert "unknown robot subclass 'p9zz'" in note and "default" in note


# Odometry ---------------------------------------------------------------------------


def sip(x, y=0, th=0):
    return arcos.decode_sip(sip_body(x=x % 32768, y=y % 32768, th=th))


def test_odometry_accumulates_across_the_position_wrap():
    odo = arcos.Odometry(arcos.PARAMS["p3at-sh"])
    odo.update(sip(32000))
    for x in range(32100, 34001, 100):  # passes 32767 -> 0
        pose = odo.update(sip(x))
    assert pose.x == pytest.approx(2.0)
    for x in range(33900, 31499, -100):  # and back below the wrap
        pose = odo.update(sip(x))
    assert pose.x == pytest.approx(-0.5)


def test_p3at_and_p3at_sh_differ_by_the_distance_factor():
    for subclass, factor in (("p3at", 0.465), ("p3at-sh", 1.0)):
        odo = arcos.Odometry(arcos.PARAMS[subclass])
        odo.update(sip(0))
        pose = odo.update(sip(1000))
        assert pose.x == pytest.approx(1000 * factor / 1000.0)


def test_heading_wraps_and_the_first_sip_is_the_reference():
    odo = arcos.Odometry(arcos.PARAMS["p3at-sh"])
    odo.update(sip(0, th=2000))  # the robot's counters start near +180 degrees
    pose = odo.update(sip(0, th=-2000))  # +96 units: crossed +-2048
    assert pose.theta == pytest.approx(96 * math.tau / 4096)
    # Driving "forward" along the counters' heading at the start is +x for us.
    odo = arcos.Odometry(arcos.PARAMS["p3at-sh"])
    odo.update(sip(0, 0, th=1024))  # robot heading +90 degrees in its own frame
    pose = odo.update(sip(0, 500, th=1024))
    assert pose.x == pytest.approx(0.5) and pose.y == pytest.approx(0.0, abs=1e-9)


def test_a_new_session_continues_from_the_pose_reached():
    odo = arcos.Odometry(arcos.PARAMS["p3at-sh"])
    odo.update(sip(100))
    odo.update(sip(1100, th=1024))  # 1 m forward, now facing +y
    odo.new_session()
    odo.update(sip(5000, 5000, th=0))  # the robot's counters restarted anywhere
    pose = odo.update(sip(5500, 5000, th=0))  # 0.5 m forward again
    assert pose.x == pytest.approx(1.0)
    assert pose.y == pytest.approx(0.5)
    assert pose.theta == pytest.approx(math.pi / 2)


def test_a_false_header_with_a_long_length_does_not_hold_back_what_follows():
    good = arcos.frame(sip_body(x=77))
    parser = arcos.PacketParser()
    out = parser.feed(b"\xfa\xfb\xc8\x01\x02" + good)  # announces 200 bytes
    assert [arcos.decode_sip(o).x for o in out] == [77]
    # A genuine packet split across reads is still waited for.
    parser = arcos.PacketParser()
    assert parser.feed(good[:10]) == []
    assert [arcos.decode_sip(o).x for o in parser.feed(good[10:])] == [77]
