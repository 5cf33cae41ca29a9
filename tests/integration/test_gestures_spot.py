"""`wristpilot gestures spot` on a small labelled stream made from the public Pebble
examples in tests/data (figures asserted loosely: the benchmark prints the exact ones),
and its refusals of bad stream files, each naming the row."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from server.recognition.datasets import read_ucr
from tests.support.data import UCR

TRAIN = UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TRAIN.tsv"
TEST = UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TEST.tsv"
RATE = 100.0
KEYS = {"detection_precision", "detection_recall", "named_precision", "named_recall",
        "false_per_10_min", "latency_p50_s", "latency_p90_s", "confusion", "gestures",
        "detections", "declarations_per_gesture", "non_gesture_minutes"}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "server.cli", "gestures", "spot", *args],
                          capture_output=True, text=True, timeout=600)


def write_stream(path: Path, count: int = 24, seed: int = 0) -> int:
    """Test examples, 2 to 3 s of still wrist (the examples' resting level) between
    them; returns how many were embedded."""
    test = read_ucr([TEST])
    rng = np.random.default_rng(seed)
    rows, t = [], 0.0
    for i in rng.permutation(len(test))[:count]:
        example = test.examples[i][:, 0]
        rest = float(np.median(test.examples[i][-20:, 0]))
        for _ in range(int(rng.uniform(2.0, 3.0) * RATE)):
            rows.append((t, rest + rng.normal(0.0, 0.05), ""))
            t += 1.0 / RATE
        for value in example:
            rows.append((t, float(value), test.labels[i]))
            t += 1.0 / RATE
    for _ in range(int(2 * RATE)):
        rows.append((t, rows[-1][1], ""))
        t += 1.0 / RATE
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["t", "z", "label"])
        writer.writerows((f"{a:.4f}", f"{b:.4f}", c) for a, b, c in rows)
    return count


def test_spot_on_a_stream_of_pebble_examples(tmp_path):
    stream, out = tmp_path / "stream.csv", tmp_path / "spot.json"
    embedded = write_stream(stream)
    result = run("--train", str(TRAIN), "--stream", str(stream), "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "named_recall" in result.stdout
    data = json.loads(out.read_text())
    assert set(data) >= KEYS
    assert data["method"] == "segmented" and data["rate_hz"] == pytest.approx(RATE, rel=1e-3)
    assert data["gestures"] == embedded
    matrix = np.array(data["confusion"]["matrix"])
    assert matrix[:-1].sum() == embedded  # every performance in one row
    # Found, whatever the name, and named: the Pebble examples start mid-motion, which
    # the segmenter cuts less well than the rig's gestures (the bench prints the figures).
    assert data["detection_recall"] >= 0.3
    assert data["named_recall"] >= 0.2
    assert data["declarations_per_gesture"].get("2", 0) <= 2
    assert data["detection_precision"] >= data["named_precision"]


def bad(tmp_path: Path, text: str) -> subprocess.CompletedProcess:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return run("--train", str(TRAIN), "--stream", str(path), "--json",
               str(tmp_path / "out.json"))


@pytest.mark.parametrize(("text", "message"), [
    ("time,z,label\n0.0,1.0,\n", "row 1: no `t` column"),
    ("t,z\n0.0,1.0\n", "row 1: no `label` column"),
    ("t,z,label\n0.0,1.0,\n0.01,1.0,\n0.005,1.0,\n", "row 4: t 0.005 is not after"),
    ("t,z,label\n0.0,1.0,\n0.01,nan,\n", "row 3: NaN"),
    ("t,z,label\n0.0,1.0,\n0.01,1.0,7\n", "row 3: unknown label '7'"),
    ("t,z,label\n0.0,1.0,\n0.01,x,\n", "row 3: not a number"),
])
def test_bad_stream_files_are_refused_naming_the_row(tmp_path, text, message):
    result = bad(tmp_path, text)
    assert result.returncode == 2
    assert message in result.stderr, result.stderr
    assert "bad.csv" in result.stderr
