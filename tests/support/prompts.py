"""A watch that follows a recording's prompts: rest, and each prompted gesture performed
(by the wrist model) a reaction time after its prompt."""

from __future__ import annotations

import asyncio
import time

import numpy as np

from server.recognition.synthetic import synth_gesture
from tests.support.streams import rest_stream
from tests.support.watch import WatchClient

REACTION_S = 0.4


async def perform_prompts(watch: WatchClient, until, performed: list) -> None:
    """Stream rest; REACTION_S after each prompt, perform its gesture, noting the device
    time (ms) at which it starts in `performed`. Stops when until() holds."""
    rest = rest_stream(10.0)
    rng = np.random.default_rng(5)
    pending: list = []
    seen, sent = 0, 0
    start = time.monotonic()
    while not until():
        for message in watch.received[seen:]:
            if message.get("type") == "prompt":
                pending.extend(rest[n % len(rest)] for n in range(int(REACTION_S * 50)))
                gesture_start_ms = (start + (sent + len(pending)) * 0.02) * 1000.0
                performed.append((message["gesture"], gesture_start_ms))
                pending.extend(synth_gesture(message["gesture"], 50.0, "right", rng,
                                             margin=0.0))
        seen = len(watch.received)
        rows = []
        for _ in range(2):
            sample = pending.pop(0) if pending else rest[sent % len(rest)]
            rows.append([round((start + sent * 0.02) * 1000.0, 3), *map(float, sample)])
            sent += 1
        await watch.send_samples(rows)
        delay = start + sent * 0.02 - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
