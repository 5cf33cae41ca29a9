"""Classification accuracy and speed of the recognition methods on the public
gesture recordings (UCR archive, standard train/test split), side by side.
`--data-dir DIR` reads the archive from DIR (default: the repository's copy; data_dir.py).

Each Wiimote axis is its own univariate dataset (the archive shuffled the axis files
independently). 'eval s' is the whole evaluation (fit on train, predict test) in
seconds; AllGestureWiimote has 300 + 700 = 1000 examples, the issue's 5 s budget.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import data_dir

from server.recognition.datasets import read_examples
from server.recognition.evaluation import METHODS, evaluate

DATASETS = ("GesturePebbleZ1", "GesturePebbleZ2", "AllGestureWiimoteX", "AllGestureWiimoteY",
            "AllGestureWiimoteZ")
REFERENCE = {  # the archive's summary: 1-NN DTW (learned window), ROCKET
    "GesturePebbleZ1": (82.6, 90.6), "GesturePebbleZ2": (77.9, 83.0),
    "AllGestureWiimoteX": (71.7, 79.0), "AllGestureWiimoteY": (73.0, 77.3),
    "AllGestureWiimoteZ": (65.1, 76.6),
}
TARGET = {"GesturePebbleZ1": 88.0, "GesturePebbleZ2": 80.0, "AllGestureWiimoteX": 72.0,
          "AllGestureWiimoteY": 72.0, "AllGestureWiimoteZ": 72.0}


def main(data: Path | str | None = None) -> None:
    root = data_dir.resolve(data)
    print("accuracy on the standard split (%), and time of the whole evaluation")
    print(f"{'dataset':<20}{'method':<8}{'acc %':>7}{'eval s':>8}{'us/ex':>9}"
          f"{'target':>8}{'1NN-DTW':>9}{'ROCKET':>8}")
    for name in DATASETS:
        if absent := data_dir.missing(root, (name,)):
            data_dir.report_skipped(root, name, absent)
            continue
        train = read_examples(str(root / name / f"{name}_TRAIN.tsv"))
        test = read_examples(str(root / name / f"{name}_TEST.tsv"))
        for method in METHODS:
            start = time.perf_counter()
            result = evaluate(method, train.examples, train.labels, test.examples, test.labels)
            elapsed = time.perf_counter() - start
            dtw, rocket = REFERENCE[name]
            print(f"{name:<20}{method:<8}{result['accuracy'] * 100:>7.1f}{elapsed:>8.2f}"
                  f"{result['decision_us']:>9.0f}{TARGET[name]:>8.0f}{dtw:>9.1f}{rocket:>8.1f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    data_dir.add_argument(parser)
    main(parser.parse_args().data_dir)
