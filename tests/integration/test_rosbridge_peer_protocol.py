"""The rosbridge stand-in (tests/support/rosbridge_peer.py) checked against roslibpy, a
third-party rosbridge client: roslibpy advertises, publishes and subscribes as the
driver does, the peer accepts every operation without a protocol violation, its robot
obeys the commands, and the odometry it publishes decodes in roslibpy. So the tests of
the driver against the peer are tests against the real protocol, not against a private
dialect the two share.

roslibpy runs Twisted's reactor in a thread, which can start only once per process: the
clients here are closed, never terminated."""

from __future__ import annotations

import threading
import time

import roslibpy

from server.robots import rosbridge as rb
from tests.support.rosbridge_peer import RosbridgePeer


def connected_client(peer: RosbridgePeer) -> roslibpy.Ros:
    client = roslibpy.Ros(host="127.0.0.1", port=peer.port)
    client.run(timeout=20)
    assert client.is_connected
    return client


def wait(predicate, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return bool(predicate())


def test_roslibpy_drives_the_peer_and_reads_its_odometry_as_the_driver_does():
    with RosbridgePeer() as peer:
        client = connected_client(peer)
        received: list[dict] = []
        lock = threading.Lock()

        def on_odometry(message: dict) -> None:
            with lock:
                received.append(message)

        try:
            cmd_vel = roslibpy.Topic(client, "/cmd_vel", rb.TWIST)
            cmd_vel.advertise()
            odom = roslibpy.Topic(client, "/odom", rb.ODOMETRY, throttle_rate=50)
            odom.subscribe(on_odometry)
            assert wait(lambda: len(peer.messages("subscribe")) == 1
                        and len(peer.messages("advertise")) == 1)
            # The body the driver publishes, sent by roslibpy.
            forward = rb.command_message(0.2, 0.5, stamped=False)
            obeyed = False
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:  # streamed, as the driver does
                cmd_vel.publish(roslibpy.Message(forward))
                time.sleep(0.05)
                obeyed = obeyed or (peer.v, peer.omega) == (0.2, 0.5)
            assert obeyed
            with lock:
                decoded = [rb.parse_odometry(m) for m in received]
            # What roslibpy decoded is Odometry the driver reads: the robot moved, at the
            # speed commanded.
            assert len(decoded) >= 5 and None not in decoded
            assert any(o.pose.x > 0.02 and (o.v, o.omega) == (0.2, 0.5) for o in decoded)
            cmd_vel.publish(roslibpy.Message(rb.command_message(0.0, 0.0, stamped=False)))
            assert wait(lambda: (peer.v, peer.omega) == (0.0, 0.0))
            odom.unsubscribe()
            cmd_vel.unadvertise()
            assert wait(lambda: len(peer.messages("unadvertise")) == 1
                        and len(peer.messages("unsubscribe")) == 1)
        finally:
            client.close()
        assert peer.violations == []
        # roslibpy sends at least the fields the driver sends, with the same values.
        ours = {
            "advertise": rb.advertise("/cmd_vel", rb.TWIST),
            "subscribe": rb.subscribe("/odom", rb.ODOMETRY, 50),
            "publish": rb.publish("/cmd_vel", forward),
            "unadvertise": rb.unadvertise("/cmd_vel"),
            "unsubscribe": rb.unsubscribe("/odom"),
        }
        for op, message in ours.items():
            theirs = peer.messages(op)[0].message
            assert {k: theirs.get(k) for k in message} == message, (op, theirs)


def test_roslibpy_publishes_twist_stamped_without_a_header_and_the_peer_obeys():
    """The driver's TwistStamped leaves the header out for rosbridge to fill in."""
    with RosbridgePeer() as peer:
        client = connected_client(peer)
        try:
            topic = roslibpy.Topic(client, "/diff_drive_controller/cmd_vel",
                                   "geometry_msgs/msg/TwistStamped")
            topic.advertise()
            assert wait(lambda: len(peer.messages("advertise")) == 1)
            topic.publish(roslibpy.Message(rb.command_message(-0.1, 0.0, stamped=True)))
            assert wait(lambda: peer.v == -0.1)
            # A message of the wrong type is a violation: the peer does check.
            topic.publish(roslibpy.Message(rb.twist(0.3, 0.0)))
            assert wait(lambda: peer.violations)
            assert "not a geometry_msgs/msg/TwistStamped" in peer.violations[0]
            assert peer.v != 0.3  # refused, not obeyed
            topic.unadvertise()
        finally:
            client.close()
