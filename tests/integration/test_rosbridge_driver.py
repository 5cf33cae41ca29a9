"""The ROS driver (server/robots/rosbridge.py) against a rosbridge stand-in that is a real
WebSocket server speaking protocol v2: advertise, publish, subscribe, the zero on stop
and before close, odometry, reconnection with backoff, wss://, and junk from the peer."""

from __future__ import annotations

import asyncio
import datetime
import json
import ssl
import time

import pytest

from server.api.tls import ensure_self_signed
from server.robots.factory import make_driver
from server.robots.rosbridge import RosbridgeDriver
from tests.integration.test_p2os_driver import run, stream, until
from tests.support.rosbridge_peer import RosbridgePeer
from tests.support.server import free_port

ZERO = {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}


async def connect(driver: RosbridgeDriver) -> RosbridgeDriver:
    await driver.start()
    assert await until(lambda: driver.status.status == "connected"), driver.status
    return driver


def ops(peer: RosbridgePeer, connection: int) -> list[dict]:
    return [o.message for o in peer.messages(connection=connection)]


def test_advertises_subscribes_and_publishes_zero_first():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = await connect(RosbridgeDriver(peer.url))
            try:
                assert await until(lambda: len(peer.messages()) >= 3)
                assert ops(peer, 1)[:3] == [
                    {"op": "advertise", "topic": "/cmd_vel", "type": "geometry_msgs/Twist"},
                    {"op": "subscribe", "topic": "/odom", "type": "nav_msgs/Odometry",
                     "throttle_rate": 50},
                    {"op": "publish", "topic": "/cmd_vel", "msg": ZERO}]
                assert driver.status.to_json()["kind"] == "rosbridge"
            finally:
                await driver.close()
            assert peer.violations == []

    run(scenario())


def test_streams_at_the_control_rate_one_zero_on_stop_and_odometry_gives_the_pose():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = await connect(RosbridgeDriver(peer.url))
            try:
                t0 = time.monotonic()
                await stream(driver, 0.4, 0.3, 1.0)
                assert await until(lambda: peer.v == 0.4)
                streamed = [c for c in peer.commands() if c[0] >= t0]
                assert len(streamed) >= 25 and {c[1:] for c in streamed} == {(0.4, 0.3)}
                t1 = time.monotonic()
                for _ in range(10):  # the rig's stale ticks call stop() again and again
                    await driver.stop()
                    await asyncio.sleep(0.02)
                await asyncio.sleep(0.5)
                after = [c[1:] for c in peer.commands() if c[0] >= t1]
                assert after == [(0.0, 0.0)]  # one explicit zero, no idle stream
                assert driver.status.stopped_at is not None
                # Odometry: the pose the robot reports.
                assert await until(lambda: abs(driver.pose.x - peer.x) < 0.01
                                   and abs(driver.pose.theta - peer.theta) < 0.01)
                assert driver.pose.x > 0.3 and driver.pose.theta > 0.2
                assert driver.status.odometry["x"] == pytest.approx(peer.x, abs=0.01)
            finally:
                await driver.close()
            assert peer.violations == []

    run(scenario())


def test_topics_and_twist_stamped_from_the_spec():
    async def scenario() -> None:
        with RosbridgePeer(odom_topic="/robot/odom") as peer:
            driver = make_driver(f"rosbridge:{peer.url}?cmd_vel=/robot/cmd_vel"
                                 "&odom=/robot/odom&stamped=1")
            await connect(driver)
            try:
                await stream(driver, 0.2, -0.1, 0.3)
                assert await until(lambda: peer.v == 0.2)
                first = ops(peer, 1)[:2]
                assert first == [
                    {"op": "advertise", "topic": "/robot/cmd_vel",
                     "type": "geometry_msgs/TwistStamped"},
                    {"op": "subscribe", "topic": "/robot/odom", "type": "nav_msgs/Odometry",
                     "throttle_rate": 50}]
                published = peer.messages("publish", "/robot/cmd_vel")[-1].message["msg"]
                assert set(published) == {"twist"}
                assert published["twist"]["linear"]["x"] == 0.2
                assert await until(lambda: driver.pose.x > 0.02)
            finally:
                await driver.close()
            assert peer.violations == []

    run(scenario())


def test_close_publishes_zero_then_unadvertises_and_closes():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = await connect(RosbridgeDriver(peer.url))
            await stream(driver, 0.3, 0.0, 0.3)
            await driver.close()
            assert await until(lambda: peer.open_connections == 0)
            tail = ops(peer, 1)[-3:]
            assert tail == [{"op": "publish", "topic": "/cmd_vel", "msg": ZERO},
                            {"op": "unadvertise", "topic": "/cmd_vel"},
                            {"op": "unsubscribe", "topic": "/odom"}]
            assert driver.status.status == "disconnected"
            assert peer.violations == []

    run(scenario())


def test_the_drivers_own_watchdog_publishes_one_zero_when_commands_stop():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = await connect(RosbridgeDriver(peer.url))
            try:
                await driver.send(0.5, 0.0)
                assert await until(lambda: peer.commands()[-1][1] == 0.5)
                assert await until(lambda: peer.commands()[-1][1] == 0.0, timeout=5.0)
                await asyncio.sleep(0.3)
                last, zero = peer.commands()[-2:]
            finally:
                await driver.close()
            assert (last[1], zero[1]) == (0.5, 0.0)
            assert zero[0] - last[0] >= 0.3  # it waited for the watchdog time (0.5 s)

    run(scenario())


def test_reconnects_with_backoff_and_zero_first():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = await connect(RosbridgeDriver(peer.url, backoff=(0.2, 0.8)))
            try:
                await stream(driver, 0.3, 0.0, 0.3)
                peer.drop()  # the link dies under a moving robot
                assert await until(lambda: driver.status.status == "fault")
                assert "connection lost" in driver.status.detail
                assert await until(lambda: driver.status.status == "connected")
                assert peer.connections == 2
                await asyncio.sleep(0.3)
                second = ops(peer, 2)
                assert [m["op"] for m in second[:3]] == ["advertise", "subscribe", "publish"]
                # Only the zero, until a new command comes.
                assert [c[1:] for c in peer.commands(connection=2)] == [(0.0, 0.0)]
                # rosbridge down for a while: retries back off, then it connects again.
                peer.refuse = True
                before = peer.attempts
                peer.drop(abrupt=False)
                assert await until(lambda: peer.attempts >= before + 4, timeout=10.0)
                times = peer.attempt_times[before:]
                gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
                assert gaps[0] >= 0.18 and max(gaps) >= 0.7, gaps
                assert driver.status.status == "fault"
                peer.refuse = False
                assert await until(lambda: driver.status.status == "connected", timeout=5.0)
                await stream(driver, 0.1, 0.0, 0.2)
                assert await until(lambda: peer.v == 0.1)
            finally:
                await driver.close()
            assert peer.violations == []

    run(scenario())


def test_junk_from_rosbridge_is_ignored():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = await connect(RosbridgeDriver(peer.url))
            try:
                await stream(driver, 0.3, 0.0, 0.5)
                await driver.stop()
                assert await until(lambda: abs(driver.pose.x - peer.x) < 0.005)
                pose = driver.pose
                for frame in ("not json", b"\x00\x01", "[]", '{"op": 1}',
                              json.dumps({"op": "publish", "topic": "/odom",
                                          "msg": {"pose": "nonsense"}}),
                              json.dumps({"op": "publish", "topic": "/odom",
                                          "msg": {"pose": {"pose": {
                                              "position": {"x": 1e9, "y": float("nan")},
                                              "orientation": {"x": 0, "y": 0, "z": 0,
                                                              "w": 1}}}}}),
                              json.dumps({"op": "set_level", "level": "debug"}),
                              json.dumps({"op": "status", "level": "error",
                                          "msg": "Topic /cmd_vel: type mismatch"})):
                    peer.send_raw(frame)
                assert await until(lambda: "type mismatch" in driver.status.detail)
                assert driver.status.status == "connected"
                assert driver.ignored_frames >= 6
                assert abs(driver.pose.x - pose.x) < 0.005
                await stream(driver, 0.2, 0.0, 0.2)
                assert await until(lambda: peer.v == 0.2)
            finally:
                await driver.close()

    run(scenario())


def serving(cert, key) -> ssl.SSLContext:
    """The TLS context of a rosbridge serving wss:// with that certificate."""
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.load_cert_chain(cert, key)
    return context


def test_wss_with_the_robots_certificate(tmp_path):
    cert, key = ensure_self_signed(tmp_path, "127.0.0.1")
    context = serving(cert, key)

    async def scenario() -> None:
        with RosbridgePeer(ssl_context=context) as peer:
            assert peer.url.startswith("wss://")
            driver = make_driver(f"rosbridge:{peer.url}?ca={cert}")
            await connect(driver)
            try:
                await stream(driver, 0.2, 0.0, 0.2)
                assert await until(lambda: peer.v == 0.2)
            finally:
                await driver.close()
            # Without trusting the certificate there is no connection, only a fault.
            untrusted = RosbridgeDriver(peer.url, backoff=(0.1, 0.2))
            await untrusted.start()
            try:
                assert await until(lambda: untrusted.status.status == "fault")
                assert "certificate" in untrusted.status.detail.lower()
            finally:
                await untrusted.close()

    run(scenario())


def self_signed_without_names(directory, common_name: str) -> tuple[str, str]:
    """A certificate made as `openssl req -x509 -subj /CN=...` makes it: no
    subjectAltName, so it matches no host name."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])
    now = datetime.datetime.now(datetime.UTC)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(days=1))
            .not_valid_after(now + datetime.timedelta(days=30))
            .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
            .sign(key, hashes.SHA256()))
    cert_path, key_path = directory / "nosan.pem", directory / "nosan.key"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_path.write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                           serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()))
    return str(cert_path), str(key_path)


def test_wss_with_a_certificate_made_without_names_needs_check_name_0(tmp_path):
    cert, key = self_signed_without_names(tmp_path, "127.0.0.1")
    context = serving(cert, key)

    async def scenario() -> None:
        with RosbridgePeer(ssl_context=context) as peer:
            strict = make_driver(f"rosbridge:{peer.url}?ca={cert}")
            strict.backoff = (0.1, 0.2)
            await strict.start()
            try:
                assert await until(lambda: strict.status.status == "fault")
                assert "mismatch" in strict.status.detail.lower()
            finally:
                await strict.close()
            driver = make_driver(f"rosbridge:{peer.url}?ca={cert}&check_name=0")
            await connect(driver)
            try:
                await stream(driver, 0.2, 0.0, 0.2)
                assert await until(lambda: peer.v == 0.2)
            finally:
                await driver.close()

    run(scenario())
    with pytest.raises(ValueError, match="check_name=0 needs ca"):
        make_driver("rosbridge:wss://127.0.0.1:9090?check_name=0")


def test_odometry_that_stops_while_the_socket_stays_up_is_a_fault():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = make_driver(f"rosbridge:{peer.url}")
            driver.backoff = (0.1, 0.2)
            await connect(driver)
            try:
                await stream(driver, 0.3, 0.0, 0.3)
                assert await until(lambda: peer.v == 0.3)
                peer.odom_paused = True  # the robot hung; rosbridge's socket is still up
                driving = asyncio.create_task(stream(driver, 0.3, 0.0, 5.0))
                assert await until(lambda: driver.status.status == "fault", timeout=5.0)
                driving.cancel()
                assert "no odometry on /odom" in driver.status.detail
                published = [m for m in ops(peer, 1) if m["op"] == "publish"]
                assert published[-2]["msg"]["linear"]["x"] == 0.3
                assert published[-1]["msg"] == ZERO  # the last word to the hung robot
                assert driver.velocity == (0.0, 0.0)
                peer.odom_paused = False
                assert await until(lambda: driver.status.status == "connected", timeout=5.0)
            finally:
                await driver.close()

    run(scenario())


def test_nothing_listening_is_a_fault_that_keeps_retrying():
    async def scenario() -> None:
        driver = RosbridgeDriver(f"ws://127.0.0.1:{free_port()}", backoff=(0.1, 0.2))
        await driver.start()
        try:
            assert await until(lambda: driver.status.status == "fault")
            assert "cannot connect" in driver.status.detail
        finally:
            t0 = time.monotonic()
            await driver.close()
        assert time.monotonic() - t0 < 3.0
        assert driver.status.status == "disconnected"

    run(scenario())


def test_odometry_that_never_comes_is_a_fault_with_the_reason_and_nothing_is_driven():
    """rosbridge 0.11 says nothing when a subscription fails: the absence of odometry is
    the only sign. The driver is not driveable until odometry comes, a fault (with what to
    check) once odom_timeout has passed, and connected as soon as it arrives after all."""
    async def scenario() -> None:
        with RosbridgePeer(odom_topic="/odom") as peer:
            driver = make_driver(f"rosbridge:{peer.url}?odom=/robot/odom&odom_timeout=1")
            await driver.start()
            try:
                assert await until(lambda: "waiting for odometry on /robot/odom"
                                   in driver.status.detail)
                assert driver.status.status == "connecting"
                # Commands asked for meanwhile reach nothing, and no speed is made up.
                await stream(driver, 0.387, 0.0, 0.3)
                assert driver.velocity == (0.0, 0.0)
                assert await until(lambda: driver.status.status == "fault", timeout=5.0)
                status = driver.status
                assert status.detail == ("no odometry on /robot/odom after 1 s: check the "
                                         "topic and its type (nav_msgs/Odometry)")
                assert status.speed_source == "measured"
                assert {c[1:] for c in peer.commands()} == {(0.0, 0.0)}
                # The publisher appears late: the same connection becomes driveable.
                peer.odom_topic = "/robot/odom"
                assert await until(lambda: driver.status.status == "connected", timeout=5.0)
                assert peer.connections == 1
                await stream(driver, 0.3, 0.0, 0.3)
                assert await until(lambda: peer.v == 0.3)
            finally:
                await driver.close()
            # The goodbye still went out although the session began without odometry.
            assert await until(lambda: [m["op"] for m in ops(peer, 1)[-3:]] == [
                "publish", "unadvertise", "unsubscribe"])
            assert peer.violations == []

    run(scenario())


def test_without_odometry_the_speed_shown_is_the_command_and_says_so():
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = await connect(make_driver(f"rosbridge:{peer.url}?odom=none"))
            try:
                status = driver.status
                assert status.speed_source == "commanded"
                assert "commanded, not measured" in status.detail
                assert await until(lambda: len(ops(peer, 1)) >= 2)
                assert [m["op"] for m in ops(peer, 1)] == ["advertise", "publish"]
                await stream(driver, 0.25, 0.1, 0.3)
                assert driver.velocity == (0.25, 0.1)
                assert driver.status.to_json()["speed_source"] == "commanded"
                assert driver.status.odometry is None
            finally:
                await driver.close()
            assert peer.violations == []

    run(scenario())


def test_odometry_still_missing_after_a_reconnection_says_the_robot_does_not_answer():
    """Odometry that worked before and stops: the fault, a reconnection, and no odometry
    on the new connection either is the robot not answering, not a wrong topic."""
    async def scenario() -> None:
        with RosbridgePeer() as peer:
            driver = make_driver(f"rosbridge:{peer.url}?odom_timeout=1")
            driver.backoff = (0.1, 0.2)
            await connect(driver)
            try:
                peer.odom_paused = True
                assert await until(lambda: peer.connections >= 2, timeout=10.0)
                assert await until(lambda: "after 1 s" in driver.status.detail, timeout=10.0)
                assert driver.status.status == "fault"
                assert driver.status.detail == ("no odometry on /odom after 1 s: the robot "
                                                "does not answer")
                peer.odom_paused = False
                assert await until(lambda: driver.status.status == "connected", timeout=5.0)
            finally:
                await driver.close()

    run(scenario())
