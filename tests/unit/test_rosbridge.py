"""rosbridge messages and options (server/robots/rosbridge.py, factory): what goes on
the wire, what is read back, and the --robot rosbridge:... syntax."""

import json
import math

import pytest

from server.robots import rosbridge as rb
from server.robots.factory import make_driver


def test_twist_and_twist_stamped_bodies():
    assert rb.command_message(0.2, 0.5, stamped=False) == {
        "linear": {"x": 0.2, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.5}}
    # No header: rosbridge stamps a TwistStamped whose header is left out.
    assert rb.command_message(-0.1, 0.0, stamped=True) == {
        "twist": {"linear": {"x": -0.1, "y": 0.0, "z": 0.0},
                  "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}}


def test_operations():
    assert rb.advertise("/cmd_vel", rb.TWIST) == {"op": "advertise", "topic": "/cmd_vel",
                                                  "type": "geometry_msgs/Twist"}
    assert rb.subscribe("/odom", rb.ODOMETRY, 50) == {
        "op": "subscribe", "topic": "/odom", "type": "nav_msgs/Odometry", "throttle_rate": 50}
    assert rb.unadvertise("/cmd_vel") == {"op": "unadvertise", "topic": "/cmd_vel"}
    assert rb.unsubscribe("/odom") == {"op": "unsubscribe", "topic": "/odom"}
    msg = rb.publish("/cmd_vel", rb.twist(1.0, 0.0))
    assert json.loads(json.dumps(msg)) == msg


def odometry(x=1.0, y=2.0, yaw=0.5, v=0.3, w=-0.2) -> dict:
    return {"header": {"frame_id": "odom"},
            "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0},
                              "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2),
                                              "w": math.cos(yaw / 2)}}},
            "twist": {"twist": {"linear": {"x": v, "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": w}}}}


def test_odometry_gives_the_planar_pose_and_velocity():
    odom = rb.parse_odometry(odometry(yaw=2.5))
    assert (odom.pose.x, odom.pose.y) == (1.0, 2.0)
    assert odom.pose.theta == pytest.approx(2.5)
    assert (odom.v, odom.omega) == (0.3, -0.2)
    assert rb.parse_odometry(odometry(yaw=-3.0)).pose.theta == pytest.approx(-3.0)


@pytest.mark.parametrize("bad", [
    None, [], "text", {}, {"pose": {}},
    {"pose": {"pose": {"position": {"x": "1", "y": 0}, "orientation": {}}}},
    odometry(x=float("nan")),
    odometry() | {"twist": {"twist": {"linear": {"x": True}}}},
    {"pose": {"pose": {"position": {"x": 0, "y": 0},
                       "orientation": {"x": 0, "y": 0, "z": 0, "w": 0}}}},
])
def test_malformed_odometry_is_ignored(bad):
    assert rb.parse_odometry(bad) is None


@pytest.mark.parametrize("frame", [b"\x00binary", "not json", "[1, 2]", '{"op": 3}',
                                   '{"no": "op"}', "[" * 100000])
def test_frames_that_are_not_operations(frame):
    assert rb.parse_frame(frame) is None


def test_spec_defaults_and_options():
    driver = make_driver("rosbridge:ws://10.0.0.5:9090")
    assert driver.url == "ws://10.0.0.5:9090"
    o = driver.options
    assert (o.cmd_vel, o.odom, o.stamped, o.command_type) == ("/cmd_vel", "/odom", False,
                                                               rb.TWIST)
    driver = make_driver("rosbridge:wss://robot.local:9090?cmd_vel=/robot/cmd_vel"
                         "&odom=/robot/odom&stamped=1&max_v=0.5&max_omega=1.5")
    o = driver.options
    assert driver.url == "wss://robot.local:9090"
    assert (o.cmd_vel, o.odom, o.command_type) == ("/robot/cmd_vel", "/robot/odom",
                                                    rb.TWIST_STAMPED)
    assert (driver.max_linear, driver.max_angular) == (0.5, 1.5)
    assert make_driver("rosbridge:ws://h:9090?odom=none").options.odom is None
    assert o.odom_timeout == 3.0  # the default: a few seconds
    assert make_driver("rosbridge:ws://h:9090?odom_timeout=0.5").options.odom_timeout == 0.5


def test_the_speed_is_labelled_measured_with_odometry_and_commanded_without():
    assert make_driver("rosbridge:ws://h:9090").status.to_json()["speed_source"] == \
        "measured"
    assert make_driver("rosbridge:ws://h:9090?odom=none").status.speed_source == "commanded"
    assert make_driver("p2os:/dev/ttyUSB0").status.speed_source == "measured"
    assert make_driver("sim").status.to_json()["speed_source"] == "measured"


@pytest.mark.parametrize(("spec", "message"), [
    ("rosbridge:", "expected rosbridge:ws://"),
    ("rosbridge:http://h:9090", "expected rosbridge:ws://"),
    ("rosbridge:ws://h:99999", "(?i)port out of range"),
    ("rosbridge:ws://h:9090?topic=/x", "unknown option 'topic'"),
    ("rosbridge:ws://h:9090?stamped=maybe", "stamped must be 1 or 0"),
    ("rosbridge:ws://h:9090?max_v=-1", "max_v must be a positive number"),
    ("rosbridge:ws://h:9090?cmd_vel=a b", "cmd_vel must be a ROS topic name"),
    ("rosbridge:ws://h:9090?ca=/no/such/file.pem", "ca: no such file"),
    ("rosbridge:ws://h:9090?odom=/a&odom=/b", "given twice"),
    ("rosbridge:ws://h:9090?odom_timeout=0", "odom_timeout must be a positive number"),
    ("rosbridge:ws://h:9090?odom_timeout=soon", "odom_timeout must be a positive number"),
    ("rosbridge:ws://h:9090?odom=none&odom_timeout=3", "odom_timeout needs odometry"),
])
def test_bad_specs_are_refused_with_the_reason(spec, message):
    with pytest.raises(ValueError, match=message):
        make_driver(spec)
