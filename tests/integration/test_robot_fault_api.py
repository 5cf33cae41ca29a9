"""A robot the server cannot reach: the rig state says why, and the console cannot
switch the rig to Teleoperated (the watch's Circle is refused likewise, see
test_p2os_rig)."""

from __future__ import annotations

from tests.support.server import ServerProcess, free_port


def test_mode_switch_is_refused_with_the_reason_while_the_robot_is_unreachable(tmp_path):
    port = free_port()  # nothing listens there
    server = ServerProcess(tmp_path / "data",
                           extra_args=["--robot", f"p2os:socket://127.0.0.1:{port}"]).start()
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
