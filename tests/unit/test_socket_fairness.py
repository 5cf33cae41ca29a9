"""No socket holds the web event loop with its backlog (server/api/socket_io.py): a frame
is received one per turn of the loop, so another socket's frame is handled between a
flood's; the controlling watch's backlog is caught up a few frames a turn, not one a turn
behind everyone else, yet still lets the others run; and a socket is read a little at a
time, so one read cannot bring in thousands of frames to be parsed in one go. Orders and
sizes, no timing.
"""

from __future__ import annotations

import asyncio
import socket

from server.api.socket_io import (
    SOCKET_READ_BYTES,
    TurnTaking,
    keep_buffers_small,
    receive_text,
)
from server.api.watch_socket import WATCH_FRAMES_PER_TURN


class QueuedSocket:
    """A WebSocket whose frames are all there already (a backlog read in at once): its
    receive() returns without waiting, as uvicorn's does while its queue holds frames."""

    def __init__(self, frames: int, name: str) -> None:
        self.frames = [f"{name}{k}" for k in range(frames)]

    async def receive(self) -> dict:
        if not self.frames:
            return {"type": "websocket.disconnect", "code": 1000}
        return {"type": "websocket.receive", "text": self.frames.pop(0)}


def test_a_frame_of_another_socket_is_handled_between_a_backlogs_frames() -> None:
    handled: list[str] = []

    async def serve(websocket: QueuedSocket) -> None:
        for _ in range(len(websocket.frames)):
            handled.append(str(await receive_text(websocket)))  # type: ignore[arg-type]

    async def both() -> None:
        await asyncio.gather(serve(QueuedSocket(1000, "flood")),
                             serve(QueuedSocket(1, "watch")))

    asyncio.run(both())
    assert len(handled) == 1001
    assert handled.index("watch0") < 3, handled[:5]  # not after the flood's 1000


def test_the_watchs_backlog_is_caught_up_a_few_frames_a_turn() -> None:
    handled: list[str] = []

    async def serve(websocket: QueuedSocket, per_turn: int) -> None:
        frames = TurnTaking(websocket, per_turn)  # type: ignore[arg-type]
        for _ in range(len(websocket.frames)):
            handled.append(str(await frames.receive()))

    async def both() -> None:
        await asyncio.gather(serve(QueuedSocket(1000, "other"), 1),
                             serve(QueuedSocket(4 * WATCH_FRAMES_PER_TURN, "watch"),
                                   WATCH_FRAMES_PER_TURN))

    asyncio.run(both())
    watch = [k for k, frame in enumerate(handled) if frame.startswith("watch")]
    assert len(watch) == 4 * WATCH_FRAMES_PER_TURN
    # Caught up within a few turns of the other socket's, not one frame per its frame...
    others_meanwhile = watch[-1] - watch[0] + 1 - len(watch)
    assert others_meanwhile <= 5, handled[:60]
    # ...and never all at once: the other socket ran between each few of the watch's.
    assert others_meanwhile >= 3, handled[:60]


def test_a_socket_is_read_a_little_at_a_time() -> None:
    received: list[int] = []

    async def scenario() -> None:
        loop = asyncio.get_running_loop()
        done = loop.create_future()
        total = 256 * 1024

        class Reader(asyncio.Protocol):
            def connection_made(self, transport: asyncio.BaseTransport) -> None:
                keep_buffers_small(transport)  # type: ignore[arg-type]
                transport.pause_reading()  # type: ignore[attr-defined]
                self.transport = transport

            def data_received(self, data: bytes) -> None:
                received.append(len(data))
                if sum(received) >= total and not done.done():
                    done.set_result(None)

        readers: list[Reader] = []

        def make() -> Reader:
            readers.append(Reader())
            return readers[-1]

        server = await loop.create_server(make, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        with socket.create_connection(("127.0.0.1", port)) as client:
            client.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
            await loop.sock_sendall(client, b"x" * total)  # all of it waits to be read
            while not readers:
                await asyncio.sleep(0.01)
            readers[0].transport.resume_reading()  # type: ignore[attr-defined]
            await asyncio.wait_for(done, 30)
        server.close()
        await server.wait_closed()

    asyncio.run(scenario())
    assert sum(received) == 256 * 1024
    assert max(received) <= SOCKET_READ_BYTES, max(received)
