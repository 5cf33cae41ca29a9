"""`wristpilot gestures eval` on the shared public recordings (figures asserted loosely:
the exact ones are printed by the benchmark)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

UCR = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "ucr"
KEYS = {"accuracy", "per_class", "confusion", "labels", "method", "n_train", "n_test",
        "decision_us"}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "server.cli", "gestures", "eval", *args],
                          capture_output=True, text=True, timeout=300)


def test_eval_on_the_pebble_split_prints_and_writes_json(tmp_path):
    out = tmp_path / "result.json"
    result = run("--train", str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TRAIN.tsv"),
                 "--test", str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TEST.tsv"),
                 "--method", "paper", "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "method paper: train 132 examples, test 172 examples" in result.stdout
    assert "confusion (rows: true, columns: predicted)" in result.stdout
    data = json.loads(out.read_text())
    assert set(data) >= KEYS
    assert data["n_train"] == 132 and data["n_test"] == 172
    assert data["labels"] == ["1", "2", "3", "4", "5", "6"]
    assert data["accuracy"] > 0.75  # the original method; 1-NN DTW gets 0.826
    assert sum(map(sum, data["confusion"])) == 172
    assert set(data["per_class"]) == set(data["labels"])


def test_eval_with_stratified_folds(tmp_path):
    out = tmp_path / "folds.json"
    result = run("--train", str(UCR / "GesturePebbleZ2" / "GesturePebbleZ2_TRAIN.tsv"),
                 "--folds", "4", "--seed", "3", "--json", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["n_test"] == 146 and data["folds"] == 4 and data["seed"] == 3
    assert data["accuracy"] > 0.6


def test_eval_errors_name_the_problem(tmp_path):
    x = UCR / "AllGestureWiimoteX" / "AllGestureWiimoteX_TRAIN.tsv"
    pebble = UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TRAIN.tsv"
    mismatched = run("--train", f"{x},{pebble}", "--folds", "3")
    assert mismatched.returncode == 2
    assert "axis files must have aligned rows" in mismatched.stderr
    unknown = run("--train", str(pebble), "--folds", "3", "--method", "magic")
    assert unknown.returncode == 2 and "known methods are" in unknown.stderr
    missing = run("--train", str(tmp_path / "none.tsv"), "--folds", "3")
    assert missing.returncode == 2 and "cannot read" in missing.stderr
    bad_csv = tmp_path / "rec.csv"
    bad_csv.write_text("example,label,t_ms,ax\n1,up,0,0\n")
    columns = run("--train", str(bad_csv), "--folds", "3")
    assert columns.returncode == 2 and "missing column(s) ay, az, gx, gy, gz" in columns.stderr


def test_best_method_beats_the_targets_loosely_on_pebble(tmp_path):
    out = tmp_path / "best.json"
    result = run("--train", str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TRAIN.tsv"),
                 "--test", str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TEST.tsv"),
                 "--method", "best", "--json", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["method"] == "best"
    assert data["accuracy"] > 0.85  # the bench prints the exact figure (target 0.88)
