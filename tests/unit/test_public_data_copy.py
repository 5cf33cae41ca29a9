"""The copy of the UCR recordings in tests/data is what its README says: the Pebble
files whole, the Wiimote train files cut to 3 rows per class, all in the archive's TSV
format, and small enough to live in the repository."""

from __future__ import annotations

from collections import Counter

from server.recognition.datasets import read_ucr_axis
from tests.support.data import DATA, UCR, WIIMOTE_TRAIN_SUBSET

WHOLE = {("GesturePebbleZ1", "TRAIN"): 132, ("GesturePebbleZ1", "TEST"): 172,
         ("GesturePebbleZ2", "TRAIN"): 146, ("GesturePebbleZ2", "TEST"): 158}


def test_the_pebble_files_are_whole():
    for (name, split), rows in WHOLE.items():
        labels, series = read_ucr_axis(UCR / name / f"{name}_{split}.tsv")
        assert len(labels) == rows, (name, split)
        assert set(labels) == {str(k) for k in range(1, 7)}
        assert all(len(s) >= 2 for s in series)


def test_the_wiimote_subsets_hold_three_rows_of_each_class():
    for axis, path in WIIMOTE_TRAIN_SUBSET.items():
        labels, _ = read_ucr_axis(path)
        assert Counter(labels) == {str(k): 3 for k in range(1, 11)}, axis


def test_the_copy_is_small_and_cited():
    files = [p for p in DATA.rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) < 2_000_000
    readme = " ".join((DATA / "README.md").read_text().split())
    assert "The UCR Time Series Classification Archive" in readme
    assert "## Licence" in readme
