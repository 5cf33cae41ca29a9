"""The ROS driver: velocity commands and odometry over rosbridge (protocol v2, JSON over
a WebSocket, `ws://` or `wss://`).

The message building and parsing at the top are pure functions. The driver advertises
geometry_msgs/Twist (or TwistStamped) on the command topic, publishes the newest command
at the control rate while the rig streams, one explicit zero on stop (never a stream
of idle zeros, which would block other command sources) and one before it closes,
and subscribes to nav_msgs/Odometry for the pose and the measured speed. The driver
counts as connected only once odometry arrives: rosbridge 0.11 (ROS 1) sends no `status`
message when a subscription fails (a wrong topic, a type it cannot load), so odometry
that has not come within `odom_timeout` of connecting is a fault, with the reason. With
`odom=None` (odom=none in the spec) there is no odometry to wait for: the speed shown is
then the last command, and the status says so. The socket is served by the driver's
own task: the rig's send() and stop() only store the newest command, so a stalled
network never blocks the control loop. On a dropped connection it reports a fault and
reconnects with backoff, publishing zero before anything else.

rosbridge never stops a robot whose client vanished: the robot's own command timeout
(diff_drive_controller's cmd_vel_timeout) is the backstop.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import ssl
import time
from dataclasses import dataclass
from typing import Any

from websockets.asyncio.client import ClientConnection, connect

from server.robots.base import DriverStatus, LimitsFromOptions, RobotDriver
from server.sim.kinematics import P3AT, DiffDriveGeometry, Pose, limit_velocity

log = logging.getLogger(__name__)

TWIST = "geometry_msgs/Twist"
TWIST_STAMPED = "geometry_msgs/TwistStamped"
ODOMETRY = "nav_msgs/Odometry"
MAX_FRAME = 1 << 20  # bytes; an Odometry message is about 1 KB
ODOM_FRESH_S = 1.0  # odometry older than this no longer says how fast the robot goes
# Odometry that stops while the socket stays up (rosbridge or the robot hung, a link that
# passes nothing): after this long the robot is taken for not answering, a fault.
ODOM_LOST_S = 1.0


# Messages ---------------------------------------------------------------------------


def twist(v: float, omega: float) -> dict:
    return {"linear": {"x": float(v), "y": 0.0, "z": 0.0},
            "angular": {"x": 0.0, "y": 0.0, "z": float(omega)}}


def command_message(v: float, omega: float, stamped: bool) -> dict:
    """The body of a Twist, or of a TwistStamped without its header: rosbridge fills a
    missing header in with the current time."""
    return {"twist": twist(v, omega)} if stamped else twist(v, omega)


def advertise(topic: str, msg_type: str) -> dict:
    return {"op": "advertise", "topic": topic, "type": msg_type}


def unadvertise(topic: str) -> dict:
    return {"op": "unadvertise", "topic": topic}


def publish(topic: str, msg: dict) -> dict:
    return {"op": "publish", "topic": topic, "msg": msg}


def subscribe(topic: str, msg_type: str, throttle_ms: int) -> dict:
    return {"op": "subscribe", "topic": topic, "type": msg_type, "throttle_rate": throttle_ms}


def unsubscribe(topic: str) -> dict:
    return {"op": "unsubscribe", "topic": topic}


def parse_frame(text: str | bytes) -> dict | None:
    """A rosbridge operation (a JSON object with a string "op"), or None."""
    if isinstance(text, bytes):
        return None  # binary frames carry CBOR/PNG encodings we never ask for
    try:
        message = json.loads(text)
    except (ValueError, RecursionError):
        return None
    if not isinstance(message, dict) or not isinstance(message.get("op"), str):
        return None
    return message


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError("not a number")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError("not finite")
    return value


def yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading (rotation about z) of a unit quaternion."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


@dataclass(frozen=True)
class Odometry:
    pose: Pose
    v: float
    omega: float


def parse_odometry(msg: Any) -> Odometry | None:
    """A nav_msgs/Odometry message's planar pose and velocity, or None if malformed."""
    try:
        pose = msg["pose"]["pose"]
        position, q = pose["position"], pose["orientation"]
        x, y = _number(position["x"]), _number(position["y"])
        qx, qy, qz, qw = (_number(q[k]) for k in ("x", "y", "z", "w"))
        moving = msg.get("twist", {}).get("twist", {})
        v = _number(moving.get("linear", {}).get("x", 0.0))
        omega = _number(moving.get("angular", {}).get("z", 0.0))
    except (KeyError, TypeError, ValueError, AttributeError):
        return None
    if qx * qx + qy * qy + qz * qz + qw * qw < 1e-12:
        return None
    return Odometry(Pose(x, y, yaw(qx, qy, qz, qw)), v, omega)


# The driver -------------------------------------------------------------------------


@dataclass(frozen=True)
class RosbridgeOptions:
    cmd_vel: str = "/cmd_vel"
    odom: str | None = "/odom"  # None: no odometry
    stamped: bool = False  # TwistStamped instead of Twist
    max_linear: float = P3AT.max_linear_speed  # m/s
    max_angular: float = P3AT.max_angular_speed  # rad/s
    ca: str | None = None  # certificate (authority) file to trust for wss://
    # False: trust ca's certificate whatever name it was made for (a self-signed one made
    # without subjectAltName matches none); the certificate itself is still checked.
    check_name: bool = True
    throttle_ms: int = 50  # odometry at most this often
    # s after connecting: odometry that has not come by then is a fault (see above).
    odom_timeout: float = 3.0

    @property
    def command_type(self) -> str:
        return TWIST_STAMPED if self.stamped else TWIST


class _Closing(Exception):
    pass


class RosbridgeDriver(LimitsFromOptions, RobotDriver):
    kind = "rosbridge"

    def __init__(self, url: str, options: RosbridgeOptions | None = None, *,
                 command_timeout: float = 0.5, watchdog: float = 0.5,
                 backoff: tuple[float, float] = (0.5, 5.0), open_timeout: float = 5.0,
                 ping_interval: float = 1.0, ping_timeout: float = 1.0,
                 geometry: DiffDriveGeometry = P3AT) -> None:
        super().__init__(command_timeout)
        self.url = url
        self.options = options or RosbridgeOptions()
        self.watchdog = watchdog
        self.backoff = backoff
        self.open_timeout = open_timeout
        self.ping_interval = ping_interval
        self.ping_timeout = ping_timeout
        # As the Pioneer driver: max_v caps speed, max_omega the turn rate.
        self.limits = DiffDriveGeometry(geometry.wheel_radius, geometry.wheel_separation,
                                        max(geometry.max_wheel_speed, self.options.max_linear))
        self._task: asyncio.Task | None = None
        self._wake: asyncio.Event | None = None
        self._closing = False
        self._pending_vel: tuple[float, float, float] | None = None  # v, omega, stamp
        self._pending_stop = False
        self._last_request = 0.0
        self._state = "disconnected"
        self._detail = ""
        self._note = ""
        self._odom: Odometry | None = None
        self._odom_at = 0.0
        self._last_command: dict | None = None
        self._moving = False  # the last command published was not zero
        self._stop_sent = True
        self.stopped_at: float | None = None
        self.ignored_frames = 0
        self.connections = 0
        self._in_session = False  # a connection is up (driveable or waiting for odometry)

    async def start(self) -> None:
        if self._task is not None:
            return
        self._closing = False
        self._wake = asyncio.Event()
        self._state, self._detail = "connecting", f"connecting to {self.url}"
        self._task = asyncio.create_task(self._run(), name="rosbridge-driver")

    async def close(self) -> None:
        """One zero, unadvertise and unsubscribe (when connected), then close."""
        self._closing = True
        if self._wake is not None:
            self._wake.set()
        task = self._task
        if task is not None:
            if not self._in_session:
                task.cancel()  # nothing to say goodbye to: do not wait for a connect
            try:
                await asyncio.wait_for(asyncio.shield(task), 5.0)
            except (TimeoutError, asyncio.CancelledError):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            except Exception:  # the task logs its own failures
                pass
        self._task = None
        self._state, self._detail = "disconnected", "closed"

    async def _send(self, v: float, omega: float) -> None:
        v, omega = limit_velocity(v, omega, self.limits, self.options.max_linear,
                                  self.options.max_angular)
        now = time.monotonic()
        self._pending_vel = (v, omega, now)
        self._last_request = now
        if self._wake is not None:
            self._wake.set()

    async def stop(self) -> None:
        self._pending_vel = None
        self._pending_stop = True
        if self._wake is not None:
            self._wake.set()

    @property
    def pose(self) -> Pose:
        odom = self._odom
        return odom.pose if odom is not None else Pose()

    @property
    def velocity(self) -> tuple[float, float]:
        if self._state != "connected":
            return 0.0, 0.0
        odom = self._odom
        if not self.options.odom:  # nothing measures it: the command is all there is
            last = self._last_command
            return (last["v"], last["omega"]) if last else (0.0, 0.0)
        if odom is not None and time.monotonic() - self._odom_at < ODOM_FRESH_S:
            return odom.v, odom.omega
        return 0.0, 0.0  # never the command: it would show a speed nothing measured

    @property
    def status(self) -> DriverStatus:
        state, detail = self._state, self._detail
        odom = self._odom
        if state == "connected" and not self.options.odom:
            detail = "no odometry (odom=none): speeds are commanded, not measured"
        if state in ("connected", "connecting", "fault") and self._note:
            detail = f"{detail}; {self._note}" if detail else self._note
        return DriverStatus(
            self.kind, state, detail, stopped_at=self.stopped_at, target=self.url,
            robot={"cmd_vel": self.options.cmd_vel, "type": self.options.command_type,
                   "odom": self.options.odom},
            last_command=self._last_command,
            speed_source="measured" if self.options.odom else "commanded",
            odometry=None if odom is None else {
                "x": round(odom.pose.x, 4), "y": round(odom.pose.y, 4),
                "theta": round(odom.pose.theta, 5)})

    # The connection -----------------------------------------------------------------

    def _ssl(self) -> ssl.SSLContext | None:
        if not self.url.lower().startswith("wss:"):
            return None
        context = ssl.create_default_context(cafile=self.options.ca)
        if not self.options.check_name:
            context.check_hostname = False
        return context

    async def _run(self) -> None:
        attempt = 0
        while not self._closing:
            attempt += 1
            try:
                async with connect(self.url, ssl=self._ssl(), proxy=None, compression=None,
                                   open_timeout=self.open_timeout,
                                   ping_interval=self.ping_interval,
                                   ping_timeout=self.ping_timeout, close_timeout=2.0,
                                   max_size=MAX_FRAME) as ws:
                    attempt = 0
                    self.connections += 1
                    reason = await self._session(ws)
            except _Closing:
                break
            except Exception as exc:  # refused, TLS, timeouts, protocol errors, drops
                reason = f"cannot connect to {self.url}: {exc or type(exc).__name__}" \
                    if attempt else f"connection lost: {exc or type(exc).__name__}"
            self._moving = False
            if self._closing:
                break
            delay = min(self.backoff[1], self.backoff[0] * 2 ** min(max(attempt, 1) - 1, 10))
            log.warning("rosbridge %s: %s; retrying in %.1f s", self.url, reason, delay)
            self._state, self._detail = "fault", f"{reason}; reconnecting"
            await self._sleep(delay)
        self._state, self._detail = "disconnected", "closed"

    def _wake_event(self) -> asyncio.Event:
        """The event that wakes the driver task: start() makes it before the task runs."""
        if self._wake is None:
            raise RuntimeError("rosbridge driver: not started")
        return self._wake

    async def _sleep(self, delay: float) -> None:
        """Sleep, but wake up at once when the driver closes."""
        deadline = time.monotonic() + delay
        while not self._closing and time.monotonic() < deadline:
            self._wake_event().clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake_event().wait(), deadline - time.monotonic())

    async def _publish(self, ws: ClientConnection, v: float, omega: float) -> None:
        message = publish(self.options.cmd_vel,
                          command_message(v, omega, self.options.stamped))
        await ws.send(json.dumps(message))
        now = time.monotonic()
        moving = abs(v) > 1e-9 or abs(omega) > 1e-9
        if self._moving and not moving:
            self.stopped_at = now
        self._moving = moving
        self._last_command = {"name": "publish", "v": round(v, 4), "omega": round(omega, 4),
                              "at": round(now, 4)}

    async def _session(self, ws: ClientConnection) -> str:
        """Advertise, subscribe, zero; then publish until the connection fails (the
        reason) or the driver closes (_Closing)."""
        o = self.options
        self._pending_vel, self._pending_stop = None, False  # obsolete: start from zero
        await ws.send(json.dumps(advertise(o.cmd_vel, o.command_type)))
        if o.odom:
            await ws.send(json.dumps(subscribe(o.odom, ODOMETRY, o.throttle_ms)))
        await self._publish(ws, 0.0, 0.0)
        self._stop_sent = True
        started = time.monotonic()
        self._note = ""
        if o.odom:
            # Driveable once the robot says where it is and how fast it goes.
            self._state, self._detail = "connecting", f"connected to rosbridge; " \
                f"waiting for odometry on {o.odom}"
            log.info("rosbridge %s: connected; waiting for odometry on %s", self.url, o.odom)
        else:
            self._state, self._detail = "connected", ""
            log.info("rosbridge %s: connected (no odometry)", self.url)
        reader = asyncio.create_task(self._read(ws), name="rosbridge-reader")
        reader.add_done_callback(lambda _task: self._wake_event().set())
        self._in_session = True
        try:
            while True:
                if not self._wake_event().is_set():
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(self._wake_event().wait(), 0.05)
                self._wake_event().clear()
                if self._closing:
                    await self._goodbye(ws)
                    raise _Closing
                if reader.done():
                    code = ws.close_code
                    return f"connection lost (close code {code})" if code else \
                        "connection lost"
                now = time.monotonic()
                silent = now - self._odom_at
                if (o.odom and self._odom_at <= started and self._state == "connecting"
                        and now - started > o.odom_timeout):
                    # Stay on: a publisher that starts late still gets through.
                    self._state, self._detail = "fault", (
                        f"no odometry on {o.odom} after {o.odom_timeout:g} s: " + (
                            "the robot does not answer" if self._odom is not None
                            else f"check the topic and its type ({ODOMETRY})"))
                    log.warning("rosbridge %s: %s", self.url, self._detail)
                if o.odom and self._odom_at > started and silent > ODOM_LOST_S:
                    with contextlib.suppress(Exception):
                        await self._publish(ws, 0.0, 0.0)
                    return f"no odometry on {o.odom} for {silent:.1f} s: the robot does not " \
                        "answer"
                await self._step(ws)
        finally:
            self._in_session = False
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await reader

    async def _step(self, ws: ClientConnection) -> None:
        now = time.monotonic()
        stop, self._pending_stop = self._pending_stop, False
        velocity, self._pending_vel = self._pending_vel, None
        if stop and (self._moving or not self._stop_sent):
            await self._publish(ws, 0.0, 0.0)
            self._stop_sent = True
        if self._state != "connected":
            velocity = None  # waiting for odometry: not driveable, whatever asks
        if velocity is not None and now - velocity[2] <= self.command_timeout:
            await self._publish(ws, velocity[0], velocity[1])
            self._stop_sent = False
        elif self._moving and now - self._last_request > self.watchdog:
            await self._publish(ws, 0.0, 0.0)  # commands stopped coming: our own watchdog

    async def _goodbye(self, ws: ClientConnection) -> None:
        o = self.options
        with contextlib.suppress(Exception):
            await self._publish(ws, 0.0, 0.0)
            await ws.send(json.dumps(unadvertise(o.cmd_vel)))
            if o.odom:
                await ws.send(json.dumps(unsubscribe(o.odom)))
            await ws.close()

    async def _read(self, ws: ClientConnection) -> None:
        with contextlib.suppress(Exception):  # a closed connection ends the reading
            async for frame in ws:
                self._on_frame(frame)

    def _on_frame(self, frame: str | bytes) -> None:
        message = parse_frame(frame)
        if message is None:
            self.ignored_frames += 1
            return
        op = message["op"]
        if op == "publish" and self.options.odom and message.get("topic") == self.options.odom:
            odom = parse_odometry(message.get("msg"))
            if odom is None:
                self.ignored_frames += 1
                return
            self._odom, self._odom_at = odom, time.monotonic()
            if self._in_session and self._state != "connected":
                self._state, self._detail = "connected", ""
                log.info("rosbridge %s: odometry on %s: connected", self.url,
                         self.options.odom)
        elif op == "status":
            level, text = message.get("level"), message.get("msg")
            if level in ("error", "warning") and isinstance(text, str):
                self._note = f"rosbridge {level}: {text[:200]}"
        else:
            self.ignored_frames += 1
