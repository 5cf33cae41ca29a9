"""Soak at CI size: 75 s of drives with bad frames interleaved, reconnects and study
trials on one rig (bench/bench_soak.py, which `make bench` runs for 30 minutes).

Every bad frame was answered with an error frame, the dead man tripped exactly as often
as the watch deliberately went silent while teleoperated, every trial is as it was left
(completed with consistent pins, penalty and total, telemetry and its export row; or
aborted with its reason), the server logged no traceback, and its resident memory grew
by less than a loose bound after the first cycle (the figure itself is the bench's).
"""

from __future__ import annotations

from bench.bench_soak import run_soak

SECONDS = 75.0
RSS_GROWTH_BOUND_KIB = 50 * 1024


def test_a_soak_keeps_the_dead_man_honest_the_trials_intact_and_memory_bounded(tmp_path):
    result = run_soak(SECONDS, seed=3, data_dir=tmp_path / "data")
    assert result.problems == []
    assert result.cycles >= 3 and result.trials_completed >= 1
    assert result.teleoperated_drives >= 1
    assert result.invalid_sent > 0 and result.invalid_answered == result.invalid_sent
    assert result.server_trips == result.deliberate_trips
    assert result.rss_end_kib - result.rss_warm_kib < RSS_GROWTH_BOUND_KIB, result
