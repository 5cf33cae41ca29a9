"""`wristpilot gestures eval` on the public recordings copied into tests/data (figures
asserted loosely: the exact ones are printed by the benchmark)."""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.support.data import UCR, WIIMOTE_TRAIN_SUBSET

KEYS = {"accuracy", "per_class", "confusion", "labels", "method", "n_train", "n_test",
        "decision_us"}


@pytest.fixture
def run(cli) -> Callable[..., subprocess.CompletedProcess[str]]:
    """run(ARGS): `wristpilot gestures eval ARGS` in this process (its output and files
    are what is tested; the closed-pipe test below runs a real one)."""
    return functools.partial(cli, "gestures", "eval")


def test_eval_on_the_pebble_split_prints_and_writes_json(tmp_path, run):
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


def test_eval_with_stratified_folds(tmp_path, run):
    out = tmp_path / "folds.json"
    result = run("--train", str(UCR / "GesturePebbleZ2" / "GesturePebbleZ2_TRAIN.tsv"),
                 "--folds", "4", "--seed", "3", "--json", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["n_test"] == 146 and data["folds"] == 4 and data["seed"] == 3
    assert data["accuracy"] > 0.6


def test_eval_errors_name_the_problem(tmp_path, run):
    x = WIIMOTE_TRAIN_SUBSET["X"]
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
    one_class = tmp_path / "one.tsv"
    one_class.write_text("".join(f"1\t{i}\t{i + 1}\t{i + 2}\n" for i in range(6)))
    for method in ("paper", "best"):
        single = run("--train", str(one_class), "--test", str(one_class), "--method", method)
        assert single.returncode == 2 and "at least two classes" in single.stderr
    unwritable = run("--train", str(pebble), "--folds", "2", "--method", "paper", "--json",
                     str(tmp_path / "no" / "such" / "dir.json"))
    assert unwritable.returncode == 2 and "--json" in unwritable.stderr
    assert "Traceback" not in unwritable.stderr


def test_best_method_beats_the_targets_loosely_on_pebble(tmp_path, run):
    out = tmp_path / "best.json"
    result = run("--train", str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TRAIN.tsv"),
                 "--test", str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TEST.tsv"),
                 "--method", "best", "--json", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["method"] == "best"
    assert data["accuracy"] > 0.85  # the bench prints the exact figure (target 0.88)


def _as_ts(tsv: Path, out: Path, names: dict[str, str]) -> Path:
    """The UCR TSV file as the archive's .ts format, its labels renamed by names."""
    rows = []
    for line in tsv.read_text().splitlines():
        label, *values = line.split()
        kept = [v for v in values if v.lower() != "nan"]
        rows.append(",".join(kept + ["?"] * (len(values) - len(kept))) + ":" + names[label])
    out.write_text("@problemName Converted\n@timeStamps false\n@missing true\n"
                   "@univariate true\n@equalLength false\n"
                   f"@classLabel true {' '.join(names.values())}\n@data\n"
                   + "\n".join(rows) + "\n")
    return out


def test_a_ts_file_with_word_labels_evaluates_as_its_tsv_does(tmp_path, run):
    folder = UCR / "GesturePebbleZ1"
    names = {str(i): f"gesture{i}" for i in range(1, 7)}
    train = _as_ts(folder / "GesturePebbleZ1_TRAIN.tsv", tmp_path / "train.ts", names)
    test = _as_ts(folder / "GesturePebbleZ1_TEST.tsv", tmp_path / "test.ts", names)
    as_ts, as_tsv = tmp_path / "ts.json", tmp_path / "tsv.json"
    assert run("--train", str(train), "--test", str(test), "--json", str(as_ts)).returncode == 0
    assert run("--train", str(folder / "GesturePebbleZ1_TRAIN.tsv"),
               "--test", str(folder / "GesturePebbleZ1_TEST.tsv"),
               "--json", str(as_tsv)).returncode == 0
    ts, tsv = json.loads(as_ts.read_text()), json.loads(as_tsv.read_text())
    assert ts["labels"] == [names[label] for label in tsv["labels"]]
    assert (ts["n_train"], ts["n_test"]) == (132, 172)
    assert ts["confusion"] == tsv["confusion"] and ts["accuracy"] == tsv["accuracy"]


def test_output_into_a_closed_pipe_ends_quietly(tmp_path):
    # `wristpilot gestures eval ... | head -1`: the reader has gone before the rest.
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        result = subprocess.run(
            [sys.executable, "-m", "server.cli", "gestures", "eval", "--train",
             str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TRAIN.tsv"), "--folds", "3"],
            stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(write_end)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr and "BrokenPipeError" not in result.stderr
