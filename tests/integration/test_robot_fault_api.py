"""A robot the server cannot reach: the rig state says why, and the console cannot
switch the rig to Teleoperated (the watch's Circle is refused likewise, see
test_p2os_rig). A ROS robot whose odometry never comes is such a robot too."""

from __future__ import annotations

from tests.support.rosbridge_peer import RosbridgePeer
from tests.support.server import InProcessServer, free_port


def test_mode_switch_is_refused_with_the_reason_while_the_robot_is_unreachable(
        tmp_path, migrated_sqlite):
    port = free_port()  # nothing listens there
    server = InProcessServer(tmp_path / "data", template=migrated_sqlite,
                             robots=(f"p2os:socket://127.0.0.1:{port}",)).start()
    try:
        with server.client(admin=True) as c:
            rigs = c.get("/api/rigs").json()["rigs"]
            assert [r["rig"] for r in rigs] == ["robot"]
            refused = c.post("/api/rigs/robot/mode", json={"mode": "teleoperated"})
            assert refused.status_code == 409
            detail = refused.json()["detail"]
            # The robot's state is the reason, not the missing watch.
            assert "robot" in detail and "watch" not in detail, detail
            assert c.get("/api/rigs/robot").json()["mode"] == "autonomous"
    finally:
        server.stop()


def test_a_ros_robot_whose_odometry_never_comes_is_a_fault_the_console_is_told(
        tmp_path, migrated_sqlite):
    """rosbridge 0.11 reports no failed subscription: the rig stays Autonomous, the
    reason says what to check, teleoperation is refused, and no speed is made up."""
    with RosbridgePeer() as peer:
        server = InProcessServer(tmp_path / "data", template=migrated_sqlite, robots=(
            f"rosbridge:{peer.url}?odom=/wrong/odom&odom_timeout=1",)).start()
        try:
            state = server.wait_for(lambda s: s["fault"] is not None, timeout=15.0,
                                    rig="robot")
            reason = state["fault"]["reason"]
            assert "no odometry on /wrong/odom after 1 s: check the topic and its type" \
                in reason, reason
            assert state["mode"] == "autonomous" and state["v"] == 0.0
            assert state["driver"]["status"] == "fault"
            assert state["driver"]["speed_source"] == "measured"
            with server.client(admin=True) as c:
                refused = c.post("/api/rigs/robot/mode", json={"mode": "teleoperated"})
                assert refused.status_code == 409
                assert "no odometry on /wrong/odom" in refused.json()["detail"]
            assert {cmd[1:] for cmd in peer.commands()} <= {(0.0, 0.0)}
        finally:
            server.stop()


def test_a_ros_robot_without_odometry_is_driveable_and_its_speed_is_labelled_commanded(
        tmp_path, migrated_sqlite):
    with RosbridgePeer() as peer:
        server = InProcessServer(tmp_path / "data", template=migrated_sqlite,
                                 robots=(f"rosbridge:{peer.url}?odom=none",)).start()
        try:
            state = server.wait_for(lambda s: s["driver"]["status"] == "connected",
                                    timeout=15.0, rig="robot")
            assert state["fault"] is None
            assert state["driver"]["speed_source"] == "commanded"
            assert "commanded, not measured" in state["driver"]["detail"]
            with server.client(admin=True) as c:
                response = c.post("/api/rigs/robot/mode", json={"mode": "teleoperated"})
                if response.status_code == 409:  # for the missing watch, not the robot
                    detail = response.json()["detail"]
                    assert "watch" in detail and "robot" not in detail, detail
        finally:
            server.stop()
