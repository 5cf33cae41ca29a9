"""Reading labelled examples: UCR TSV axis files, UEA .ts files and WristPilot recording
CSVs, and the clear errors bad files get."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition.datasets import DatasetError, read_examples, read_recordings_csv
from tests.support.data import UCR


def write(path, text: str):
    path.write_text(text)
    return path


def test_ucr_axis_files_become_multichannel_examples_without_padding(tmp_path):
    x = write(tmp_path / "X.tsv", "1\t0.1\t0.2\t0.3\tNaN\n2\t1.0\t2.0\t3.0\t4.0\n")
    y = write(tmp_path / "Y.tsv", "1\t-0.1\t-0.2\t-0.3\tNaN\n2\t5.0\t6.0\t7.0\t8.0\n")
    data = read_examples(f"{x},{y}")
    assert data.labels == ["1", "2"]
    assert data.channels == 2
    np.testing.assert_allclose(data.examples[0], [[0.1, -0.1], [0.2, -0.2], [0.3, -0.3]])
    assert data.examples[1].shape == (4, 2)


def test_the_archive_files_read(tmp_path):
    data = read_examples(str(UCR / "GesturePebbleZ1" / "GesturePebbleZ1_TRAIN.tsv"))
    assert len(data) == 132
    assert sorted(set(data.labels)) == ["1", "2", "3", "4", "5", "6"]
    assert all(np.isfinite(e).all() and len(e) > 10 for e in data.examples)


@pytest.mark.parametrize(("x_text", "y_text", "message"), [
    ("1\t0.1\t0.2\n2\t0.3\t0.4\n", "1\t0.1\t0.2\n", "1 examples, but .* has 2"),
    ("1\t0.1\t0.2\n2\t0.3\t0.4\n", "1\t0.1\t0.2\n3\t0.3\t0.4\n", "label 3 where"),
])
def test_axis_files_that_do_not_align_are_refused(tmp_path, x_text, y_text, message):
    x = write(tmp_path / "X.tsv", x_text)
    y = write(tmp_path / "Y.tsv", y_text)
    with pytest.raises(DatasetError, match=message):
        read_examples(f"{x},{y}")


@pytest.mark.parametrize(("text", "message"), [
    ("1\t0.1\tNaN\t0.3\n", r"NaN, \? or infinity inside the series"),
    ("1\t0.1\tabc\n", ":1: not a number"),
    ("1\t0.5\n", "a label and at least two values"),
    ("", "no examples"),
])
def test_bad_ucr_files_name_the_problem(tmp_path, text, message):
    path = write(tmp_path / "bad.tsv", text)
    with pytest.raises(DatasetError, match=message):
        read_examples(str(path))


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(DatasetError, match="cannot read"):
        read_examples(str(tmp_path / "nope.tsv"))


def test_a_binary_file_is_a_clear_error(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(DatasetError, match="rec.csv: not a text file"):
        read_examples(str(path))


def test_ucr_labels_may_be_words_and_numbers_are_one_class_however_written(tmp_path):
    # The UEA archive's sets, written one file per axis, keep labels like "Badminton".
    words = write(tmp_path / "words.tsv", "Standing\t0.1\t0.2\nBadminton\t1\t2\t3\n")
    assert read_examples(str(words)).labels == ["Standing", "Badminton"]
    numbers = write(tmp_path / "numbers.tsv", "1.0\t0.1\t0.2\n1\t1\t2\n2.5\t3\t4\n")
    assert read_examples(str(numbers)).labels == ["1", "1", "2.5"]


TS = """# the UEA archive's .ts format
@problemName Toy
@timeStamps false
@missing true
@univariate false
@dimensions 2
@equalLength false
@classLabel true Walking Badminton
@data
0.1,0.2,0.3,?:1.0,2.0,3.0,?:Walking

4,5,6,7:8,9,10,11:Badminton
"""


def test_ts_files_become_multichannel_examples_without_padding(tmp_path):
    data = read_examples(str(write(tmp_path / "toy.ts", TS)))
    assert data.labels == ["Walking", "Badminton"]
    assert data.channels == 2
    np.testing.assert_allclose(data.examples[0], [[0.1, 1.0], [0.2, 2.0], [0.3, 3.0]])
    np.testing.assert_allclose(data.examples[1][:, 1], [8, 9, 10, 11])


@pytest.mark.parametrize(("text", "message"), [
    (TS.split("@data")[0], "no @data line: not a .ts file"),
    (TS.replace("@data\n", ""), ":9: data before the @data line"),
    (TS.replace("@timeStamps false", "@timeStamps true"), ":3: time-stamped series"),
    (TS.replace("@classLabel true Walking Badminton", "@classLabel false"),
     ":8: @classLabel false: the examples must be labelled"),
    (TS.replace(":Badminton", ":Running"), ":12: label 'Running' is not one @classLabel"),
    (TS.replace("8,9,10,11:", ""), ":12: 1 dimension(s), the first example has 2"),
    (TS.replace("8,9,10,11", "8,9,10"), ":12: its dimensions have different lengths (4, 3)"),
    (TS.replace("8,9,10,11", "8,x,10,11"), ":12: dimension 2: not a number: 'x'"),
    (TS.replace("0.1,0.2,0.3,?", "0.1,?,0.3,?"), r":10: dimension 1: NaN, \? or infinity inside"),
    (TS.replace("@problemName Toy", "Toy"), ":2: data before the @data line"),
    (TS.split("@data")[0] + "@data\n", "no examples after @data"),
])
def test_bad_ts_files_name_the_problem(tmp_path, text, message):
    path = write(tmp_path / "bad.ts", text)
    with pytest.raises(DatasetError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_examples(str(path))


def test_a_ts_file_goes_alone(tmp_path):
    ts = write(tmp_path / "toy.ts", TS)
    tsv = write(tmp_path / "X.tsv", "1\t0.1\t0.2\n")
    with pytest.raises(DatasetError, match="one .ts file, or UCR axis files"):
        read_examples(f"{ts},{tsv}")


HEADER = "example,label,t_ms,ax,ay,az,gx,gy,gz\n"


def csv_rows(example: str, label: str, n: int, t0: float = 0.0, step: float = 17.0) -> str:
    return "".join(f"{example},{label},{t0 + step * i},{i},0,9.8,0,0,{0.1 * i}\n"
                   for i in range(n))


def test_recordings_csv_groups_examples_and_resamples_to_50_hz(tmp_path):
    path = write(tmp_path / "rec.csv", HEADER + csv_rows("a", "circle", 30)
                 + csv_rows("b", "up", 20, t0=5000.0))
    data = read_recordings_csv(path)
    assert data.labels == ["circle", "up"]
    assert data.channels == 6
    # 29 intervals of 17 ms = 493 ms -> 25 grid samples at 20 ms (plus the first).
    assert len(data.examples[0]) == 25
    # Linear ramps stay linear on the grid: ax went up by 1 per 17 ms.
    np.testing.assert_allclose(np.diff(data.examples[0][:, 0]), 20.0 / 17.0, atol=1e-9)


@pytest.mark.parametrize(("body", "message"), [
    ("example,label,t_ms,ax,ay,az\n1,up,0,0,0,9.8\n", "missing column(s) gx, gy, gz"),
    (HEADER + "1,up,0,0,0,NaN,0,0,0\n", ":2: NaN or infinity"),
    (HEADER + "1,up,0,0,0,x,0,0,0\n", ":2: t_ms and the six channels must be numbers"),
    (HEADER + "1,up,0,0,0,9.8,0,0,0\n1,down,20,0,0,9.8,0,0,0\n", "has two labels"),
    (HEADER + "1,up,40,0,0,9.8,0,0,0\n1,up,20,0,0,9.8,0,0,0\n", "t_ms goes backwards"),
    (HEADER + "1,up,0,0,0,9.8,0,0,0\n", "only 1 samples"),
    (HEADER, "no samples"),
    ("", "empty file"),
    ("example,label,t_ms,ax,ax,ay,az,gx,gy,gz\n1,up,0,999,0,0,9.8,0,0,0\n",
     "column(s) ax appear more than once"),
    (HEADER + "1,up,0,0,0,1e300,0,0,0\n", ":2: az .* m/s.2 is beyond a watch's range"),
    (HEADER + "1,up,0,0,0,9.8,0,-40,0\n", ":2: gy -40 rad/s is beyond a watch's range"),
    (HEADER + "1,up,5,0,0,9.8,0,0,0\n" * 4,
     "example 1: all its samples have the same t_ms"),
])
def test_bad_recording_csv_names_the_problem(tmp_path, body, message):
    path = write(tmp_path / "bad.csv", body)
    with pytest.raises(DatasetError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_recordings_csv(path)
