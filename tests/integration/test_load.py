"""Load at CI size: 10 watches streaming a drive at 50 Hz to 10 sim rigs of one server,
from a separate load-generator process (bench/bench_load.py, which runs the bigger
sweep and prints the latency figures).

Asserts outcomes only, no timing: every watch was welcomed and had its Circle
recognised, every rig was teleoperated and drove forward, no frame was refused, the
server counted every batch, and no dead man tripped (every watch streamed all through,
and the streams ended by closing their sockets, which is a disconnect, not a trip).
"""

from __future__ import annotations

import math

from bench.bench_load import PER_BATCH, run_load
from tests.support.streams import drive_stream

WATCHES = 10
SECONDS = 10.0


def test_ten_watches_drive_ten_rigs_without_a_dead_man_trip(tmp_path) -> None:
    result = run_load(WATCHES, SECONDS, data_dir=tmp_path / "data")
    assert not result.errors, result.errors[:3]
    assert all(w["teleoperated"] for w in result.watches), result.watches
    assert result.rigs_driving == WATCHES
    sent = sum(w["sent"] for w in result.watches)
    samples, _ = drive_stream(hold=SECONDS - 3.7)  # the generator's stream
    assert sent == WATCHES * math.ceil(len(samples) / PER_BATCH)
    assert result.imu_messages == sent
    assert result.trips_window == 0 and result.trips_run == 0
    assert result.observations > 0
