"""The console labels the speed it shows: "measured" where the robot reports its motion
(the simulator's kinematics, a Pioneer's SIPs, ROS odometry), "commanded" for a ROS robot
configured without odometry, whose speed is only what it was told."""

from __future__ import annotations

from playwright.sync_api import expect

from tests.support.pages import open_console
from tests.support.rosbridge_peer import RosbridgePeer
from tests.support.server import InProcessServer

LABELS = ".gauges [data-role='speed-source']"


def test_the_simulators_speed_is_labelled_measured(browser, server):
    console = open_console(browser, server)
    try:
        labels = console.locator(LABELS)
        expect(labels).to_have_count(2)
        expect(labels.first).to_have_text("measured")
        expect(labels.nth(1)).to_have_text("measured")
    finally:
        console.close()


def test_a_ros_robot_without_odometry_shows_its_speed_as_commanded(browser, tmp_path,
                                                                    migrated_sqlite):
    with RosbridgePeer() as peer:
        running = InProcessServer(tmp_path / "data", template=migrated_sqlite,
                                  robots=(f"rosbridge:{peer.url}?odom=none",)).start()
        try:
            console = open_console(browser, running)
            try:
                labels = console.locator(LABELS)
                expect(labels.first).to_have_text("commanded")
                expect(labels.first).to_have_attribute("title", "the last command sent: "
                                                       "the robot reports no odometry, it "
                                                       "may not be moving")
                expect(console.locator("[data-role='driver-detail']")).to_contain_text(
                    "speeds are commanded, not measured")
            finally:
                console.close()
        finally:
            running.stop()
