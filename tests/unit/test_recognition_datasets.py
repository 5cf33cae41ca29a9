"""Axis files that share labels row by row but not recordings are refused: the axes of
one recording have one length."""

from __future__ import annotations

import pytest

from server.recognition.datasets import DatasetError, read_examples
from tests.support.data import WIIMOTE_TRAIN_SUBSET


def test_rows_of_other_lengths_on_another_axis_are_refused(tmp_path):
    x = tmp_path / "X.tsv"
    y = tmp_path / "Y.tsv"
    x.write_text("1\t0.1\t0.2\t0.3\n1\t0.1\t0.2\n2\t1\t2\t3\t4\n")
    y.write_text("1\t0.1\t0.2\n1\t0.1\t0.2\t0.3\n2\t1\t2\t3\t4\n")
    with pytest.raises(DatasetError, match="2 of 3 rows differ in length"):
        read_examples(f"{x},{y}")
    y.write_text("1\t0.1\t0.2\t0.3\n1\t0.1\t0.2\t0.3\n2\t1\t2\t3\t4\n")  # one odd row: kept
    assert read_examples(f"{x},{y}").channels == 2


def test_the_archive_wiimote_axis_files_are_not_aligned():
    files = ",".join(str(WIIMOTE_TRAIN_SUBSET[a]) for a in "XYZ")
    with pytest.raises(DatasetError, match="axis files must have aligned rows"):
        read_examples(files)
