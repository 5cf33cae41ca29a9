"""`wristpilot gestures eval` on what users feed it: the archive's ARFF files (univariate
and multivariate), formats it does not read, a test class the training set lacks, and
labels longer than the table's header."""

from __future__ import annotations

import functools
import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.support.data import UCR

ARFF = Path(__file__).resolve().parents[1] / "data" / "arff"
PEBBLE = UCR / "GesturePebbleZ1"


@pytest.fixture
def run(cli) -> Callable[..., subprocess.CompletedProcess[str]]:
    """run(ARGS): `wristpilot gestures eval ARGS` in this process (its output and files
    are what is tested; the closed-pipe test below runs a real one)."""
    return functools.partial(cli, "gestures", "eval")


def _as_arff(tsv: Path, out: Path) -> Path:
    """The UCR TSV file as the archive's univariate ARFF: '?' padding, the class last."""
    rows = [line.split() for line in tsv.read_text().splitlines()]
    width = max(len(row) - 1 for row in rows)
    labels = sorted({row[0] for row in rows}, key=float)
    lines = ["% converted from the UCR TSV", "@relation Converted"]
    lines += [f"@attribute att{i + 1} numeric" for i in range(width)]
    lines += ["@attribute target {" + ",".join(labels) + "}", "@data"]
    for label, *values in rows:
        values = ["?" if v.lower() == "nan" else v for v in values]
        lines.append(",".join(values + ["?"] * (width - len(values)) + [label]))
    out.write_text("\n".join(lines) + "\n")
    return out


def test_an_arff_split_evaluates_as_its_tsv_does(tmp_path, run):
    train = _as_arff(PEBBLE / "GesturePebbleZ1_TRAIN.tsv", tmp_path / "train.arff")
    test = _as_arff(PEBBLE / "GesturePebbleZ1_TEST.tsv", tmp_path / "test.arff")
    as_arff, as_tsv = tmp_path / "arff.json", tmp_path / "tsv.json"
    result = run("--train", str(train), "--test", str(test), "--json", str(as_arff))
    assert result.returncode == 0, result.stderr
    assert "method paper: train 132 examples, test 172 examples, 1 channel(s)" in result.stdout
    assert run("--train", str(PEBBLE / "GesturePebbleZ1_TRAIN.tsv"),
               "--test", str(PEBBLE / "GesturePebbleZ1_TEST.tsv"),
               "--json", str(as_tsv)).returncode == 0
    arff, tsv = json.loads(as_arff.read_text()), json.loads(as_tsv.read_text())
    assert arff["labels"] == tsv["labels"]
    assert arff["confusion"] == tsv["confusion"] and arff["accuracy"] == tsv["accuracy"]


def test_a_multivariate_relational_arff_evaluates(tmp_path, run):
    out = tmp_path / "mv.json"
    fixture = str(ARFF / "ToyMultivariate_TRAIN.arff")
    result = run("--train", fixture, "--folds", "3", "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "train 6 examples" in result.stdout and "2 channel(s)" in result.stdout
    data = json.loads(out.read_text())
    assert data["labels"] == ["Arm raise", "Standing"]
    assert data["n_test"] == 6 and sum(map(sum, data["confusion"])) == 6
    assert data["warnings"] == []


def test_a_format_not_read_is_refused_with_the_formats_that_are(tmp_path, run):
    sheet = tmp_path / "gestures.xlsx"
    sheet.write_bytes(b"PK\x03\x04 not really a spreadsheet")
    result = run("--train", str(sheet), "--folds", "3")
    assert result.returncode == 2
    assert "gestures.xlsx: .xlsx files are not read; the formats read are" in result.stderr
    for named in (".tsv", ".ts file", ".arff", "recordings .csv"):
        assert named in result.stderr, named
    assert "Traceback" not in result.stderr


def _tsv(path: Path, rows: list[tuple[str, list[float]]]) -> Path:
    path.write_text("".join(label + "\t" + "\t".join(f"{v:g}" for v in values) + "\n"
                            for label, values in rows))
    return path


UP = [0.0, 1.0, 2.0, 3.0, 2.0, 1.0, 0.0]
DOWN = [3.0, 2.0, 1.0, 0.0, 1.0, 2.0, 3.0]
FLAT = [1.0, 1.0, 1.1, 1.0, 0.9, 1.0, 1.0]


def test_a_test_class_absent_from_training_is_named_in_a_warning(tmp_path, run):
    train = _tsv(tmp_path / "train.tsv", [("up", UP), ("up", UP[::-1]),
                                          ("down", DOWN), ("down", DOWN[::-1])])
    test = _tsv(tmp_path / "test.tsv", [("up", UP), ("down", DOWN), ("wave", FLAT),
                                        ("wave", FLAT)])
    out = tmp_path / "result.json"
    result = run("--train", str(train), "--test", str(test), "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "warning: test class 'wave' (2 example(s)) is absent from the training set" \
        in result.stderr
    data = json.loads(out.read_text())
    assert data["untrained_classes"] == ["wave"]
    assert len(data["warnings"]) == 1 and "'wave'" in data["warnings"][0]
    assert data["per_class"]["wave"]["recall"] == 0.0
    # Both classes trained on: no warning.
    clean = run("--train", str(train), "--test", str(train), "--json", str(out))
    assert clean.returncode == 0 and "warning" not in clean.stderr
    assert json.loads(out.read_text())["warnings"] == []


def test_the_per_class_table_aligns_long_labels(tmp_path, run):
    long_name = "clockwise_circle_with_the_left_wrist"
    train = _tsv(tmp_path / "train.tsv", [("up", UP), ("up", UP[::-1]),
                                          (long_name, DOWN), (long_name, DOWN[::-1])])
    result = run("--train", str(train), "--test", str(train))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if "precision" in line)
    table = lines[header:header + 3]
    assert [line.split()[0] for line in table] == ["class", long_name, "up"]
    # Every column ends where its heading does, whatever the label's length.
    for heading in ("class", "precision", "recall", "support"):
        end = table[0].index(heading) + len(heading)
        for row in table[1:]:
            assert row[end - 1] != " " and (len(row) == end or row[end] == " "), (heading, row)
    assert len({len(line) for line in table}) == 1
