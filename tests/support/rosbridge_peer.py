"""A rosbridge stand-in for tests: a real WebSocket server speaking rosbridge protocol v2
(JSON), run on its own event loop in a thread so that a test, an in-process driver or
a `wristpilot serve` subprocess can all talk to it.

It records every operation it receives with its receive time, checks them against the
protocol (JSON objects with an "op"; publish only on a topic this connection advertised,
with a message of the advertised type), drives a simulated robot from the newest
command (with a command timeout, like diff_drive_controller) and publishes
nav_msgs/Odometry to subscribers. Faults for tests: drop every connection, refuse new
ones for a while, send raw frames.
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import json
import math
import ssl
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from websockets.asyncio.server import ServerConnection, serve

COMMAND_TYPES = {"geometry_msgs/Twist", "geometry_msgs/msg/Twist",
                 "geometry_msgs/TwistStamped", "geometry_msgs/msg/TwistStamped"}


@dataclass(frozen=True)
class Op:
    t: float  # monotonic receive time
    connection: int
    message: dict


@dataclass
class _Client:
    number: int
    ws: ServerConnection
    advertised: dict[str, str] = field(default_factory=dict)
    subscribed: dict[str, int] = field(default_factory=dict)  # topic -> throttle ms
    last_odom: float = 0.0


def _is_vector(value: object) -> bool:
    return (isinstance(value, dict) and set(value) == {"x", "y", "z"}
            and all(isinstance(value[k], int | float) and math.isfinite(value[k])
                    for k in "xyz"))


def _is_twist(value: object) -> bool:
    return (isinstance(value, dict) and set(value) == {"linear", "angular"}
            and _is_vector(value["linear"]) and _is_vector(value["angular"]))


class RosbridgePeer:
    def __init__(self, ssl_context: ssl.SSLContext | None = None, odom_topic: str = "/odom",
                 odom_rate: float = 20.0, cmd_timeout: float = 0.5) -> None:
        self.ssl_context = ssl_context
        self.odom_topic = odom_topic
        self.odom_period = 1.0 / odom_rate
        self.cmd_timeout = cmd_timeout
        self.lock = threading.Lock()
        self.ops: list[Op] = []
        self.violations: list[str] = []
        self.connections = 0  # accepted so far
        self.attempts = 0  # connection attempts, refused ones included
        self.attempt_times: list[float] = []
        self.refuse = False
        self.odom_paused = False  # the robot (or rosbridge) hung: the socket stays up
        self.x = self.y = self.theta = 0.0
        self.v = self.omega = 0.0
        self._last_cmd = 0.0
        self._clients: dict[int, _Client] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self.port = 0

    @property
    def url(self) -> str:
        return f"{'wss' if self.ssl_context else 'ws'}://127.0.0.1:{self.port}"

    # Life cycle ---------------------------------------------------------------------

    def start(self) -> RosbridgePeer:
        self._thread = threading.Thread(target=self._main, name="rosbridge-peer", daemon=True)
        self._thread.start()
        if not self._ready.wait(10):
            raise RuntimeError("rosbridge peer did not start")
        return self

    def close(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(10)

    def __enter__(self) -> RosbridgePeer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _main(self) -> None:
        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(self._serve())
        finally:
            self._loop.close()

    async def _serve(self) -> None:
        self._stop = asyncio.Event()
        async with serve(self._handler, "127.0.0.1", 0, ssl=self.ssl_context,
                         process_request=self._process_request, compression=None) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            publisher = asyncio.create_task(self._publish_odometry())
            await self._stop.wait()
            publisher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await publisher

    # Test controls ------------------------------------------------------------------

    def _call(self, fn: Callable[[], object], wait: bool = True) -> None:
        """Run fn on the peer's loop. Do not wait for what needs the client to answer:
        the client may run on the calling thread's loop."""
        async def run() -> None:
            result = fn()
            if asyncio.iscoroutine(result):
                await result

        future = asyncio.run_coroutine_threadsafe(run(), self._loop)
        if wait:
            future.result(10)

    def drop(self, abrupt: bool = True) -> None:
        """End every connection: abruptly (the TCP connection just dies) or with a close
        handshake (rosbridge shutting down)."""
        async def run() -> None:
            for client in list(self._clients.values()):
                if abrupt:
                    client.ws.transport.abort()
                else:
                    await client.ws.close(1001, "going away")

        self._call(run, wait=abrupt)

    def send_raw(self, frame: str | bytes) -> None:
        async def run() -> None:
            for client in list(self._clients.values()):
                with contextlib.suppress(Exception):
                    await client.ws.send(frame)

        self._call(run)

    def messages(self, op: str | None = None, topic: str | None = None,
                 connection: int | None = None) -> list[Op]:
        with self.lock:
            return [o for o in self.ops
                    if (op is None or o.message.get("op") == op)
                    and (topic is None or o.message.get("topic") == topic)
                    and (connection is None or o.connection == connection)]

    def commands(self, topic: str = "/cmd_vel", connection: int | None = None
                 ) -> list[tuple[float, float, float]]:
        """(receive time, linear.x, angular.z) of every command published on topic."""
        out = []
        for o in self.messages("publish", topic, connection):
            msg = o.message.get("msg", {})
            body = msg.get("twist", msg)
            out.append((o.t, body["linear"]["x"], body["angular"]["z"]))
        return out

    def wait_for(self, predicate: Callable[[], object], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.01)
        return bool(predicate())

    @property
    def open_connections(self) -> int:
        return len(self._clients)

    # The protocol -------------------------------------------------------------------

    def _process_request(self, connection: ServerConnection, request):  # noqa: ANN001, ANN202
        with self.lock:
            self.attempts += 1
            self.attempt_times.append(time.monotonic())
        if self.refuse:
            return connection.respond(http.HTTPStatus.SERVICE_UNAVAILABLE, "rosbridge down\n")
        return None

    async def _handler(self, ws: ServerConnection) -> None:
        with self.lock:
            self.connections += 1
            client = _Client(self.connections, ws)
        self._clients[client.number] = client
        try:
            async for frame in ws:
                self._receive(client, frame)
        except Exception:  # an aborted connection ends here
            pass
        finally:
            self._clients.pop(client.number, None)

    def _violation(self, text: str) -> None:
        with self.lock:
            self.violations.append(text)

    def _receive(self, client: _Client, frame: str | bytes) -> None:
        now = time.monotonic()
        if isinstance(frame, bytes):
            self._violation("binary frame")
            return
        try:
            message = json.loads(frame)
        except ValueError:
            self._violation(f"not JSON: {frame[:80]!r}")
            return
        if not isinstance(message, dict) or not isinstance(message.get("op"), str):
            self._violation(f"no op: {frame[:80]!r}")
            return
        with self.lock:
            self.ops.append(Op(now, client.number, message))
        op, topic = message["op"], message.get("topic")
        if not isinstance(topic, str) or not topic:
            self._violation(f"{op} without a topic")
            return
        if op == "advertise":
            kind = message.get("type")
            if kind not in COMMAND_TYPES:
                self._violation(f"advertise {topic} with type {kind!r}")
            client.advertised[topic] = kind
        elif op == "unadvertise":
            if client.advertised.pop(topic, None) is None:
                self._violation(f"unadvertise {topic} never advertised")
        elif op == "publish":
            self._publish(client, topic, message.get("msg"), now)
        elif op == "subscribe":
            if message.get("type") not in ("nav_msgs/Odometry", "nav_msgs/msg/Odometry"):
                self._violation(f"subscribe {topic} with type {message.get('type')!r}")
            rate = message.get("throttle_rate", 0)
            client.subscribed[topic] = rate if isinstance(rate, int) else 0
        elif op == "unsubscribe":
            if client.subscribed.pop(topic, None) is None:
                self._violation(f"unsubscribe {topic} never subscribed")
        else:
            self._violation(f"unexpected op {op!r}")

    def _publish(self, client: _Client, topic: str, msg: object, now: float) -> None:
        kind = client.advertised.get(topic)
        if kind is None:
            self._violation(f"publish on {topic} before advertise")
            return
        if kind.endswith("TwistStamped"):
            ok = (isinstance(msg, dict) and set(msg) <= {"header", "twist"}
                  and _is_twist(msg.get("twist")))
        else:
            ok = _is_twist(msg)
        if not ok:
            self._violation(f"publish on {topic}: not a {kind}: {msg!r}")
            return
        body = msg.get("twist", msg)
        self._advance(now)
        self.v, self.omega = body["linear"]["x"], body["angular"]["z"]
        self._last_cmd = now

    # The robot ----------------------------------------------------------------------

    def _advance(self, now: float) -> None:
        dt = now - getattr(self, "_sim_t", now)
        self._sim_t = now
        if now - self._last_cmd > self.cmd_timeout:
            self.v = self.omega = 0.0
        if dt <= 0:
            return
        self.x += self.v * dt * math.cos(self.theta)
        self.y += self.v * dt * math.sin(self.theta)
        self.theta = math.atan2(math.sin(self.theta + self.omega * dt),
                                math.cos(self.theta + self.omega * dt))

    def odometry(self) -> dict:
        half = self.theta / 2.0
        return {"header": {"stamp": {"sec": int(time.time()), "nanosec": 0},
                           "frame_id": "odom"},
                "child_frame_id": "base_link",
                "pose": {"pose": {"position": {"x": self.x, "y": self.y, "z": 0.0},
                                  "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half),
                                                  "w": math.cos(half)}},
                         "covariance": [0.0] * 36},
                "twist": {"twist": {"linear": {"x": self.v, "y": 0.0, "z": 0.0},
                                    "angular": {"x": 0.0, "y": 0.0, "z": self.omega}},
                          "covariance": [0.0] * 36}}

    async def _publish_odometry(self) -> None:
        while True:
            await asyncio.sleep(self.odom_period)
            now = time.monotonic()
            self._advance(now)
            if self.odom_paused:
                continue
            frame = None
            for client in list(self._clients.values()):
                throttle = client.subscribed.get(self.odom_topic)
                if throttle is None or (now - client.last_odom) * 1000.0 < throttle:
                    continue
                client.last_odom = now
                if frame is None:
                    frame = json.dumps({"op": "publish", "topic": self.odom_topic,
                                        "msg": self.odometry()})
                with contextlib.suppress(Exception):
                    await client.ws.send(frame)
