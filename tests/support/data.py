"""Where the tests find the public recordings they use: the copy in tests/data/ (see its
README for what is there, its source and citation), so a clone needs nothing beside it."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"
UCR = DATA / "ucr"
# The archive's AllGestureWiimoteX/Y/Z train files cut to their first 3 rows per class
# (30 rows, format unchanged): enough to show the axis files are not row-aligned.
WIIMOTE_TRAIN_SUBSET = {axis: UCR / f"AllGestureWiimote{axis}"
                        / f"AllGestureWiimote{axis}_TRAIN_first3perclass.tsv"
                        for axis in "XYZ"}
