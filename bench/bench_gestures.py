"""Classification accuracy and speed of the recognition methods on the shared public
gesture recordings (UCR archive, standard train/test split), side by side.

Each Wiimote axis is its own univariate dataset (the archive shuffled the axis files
independently). 'eval s' is the whole evaluation (fit on train, predict test) in
seconds; AllGestureWiimote has 300 + 700 = 1000 examples, the issue's 5 s budget.
"""

from __future__ import annotations

import time
from pathlib import Path

from server.recognition.datasets import read_examples
from server.recognition.evaluation import METHODS, evaluate

UCR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ucr"
DATASETS = ("GesturePebbleZ1", "GesturePebbleZ2", "AllGestureWiimoteX", "AllGestureWiimoteY",
            "AllGestureWiimoteZ")
REFERENCE = {  # the archive's summary: 1-NN DTW (learned window), ROCKET
    "GesturePebbleZ1": (82.6, 90.6), "GesturePebbleZ2": (77.9, 83.0),
    "AllGestureWiimoteX": (71.7, 79.0), "AllGestureWiimoteY": (73.0, 77.3),
    "AllGestureWiimoteZ": (65.1, 76.6),
}
TARGET = {"GesturePebbleZ1": 88.0, "GesturePebbleZ2": 80.0, "AllGestureWiimoteX": 72.0,
          "AllGestureWiimoteY": 72.0, "AllGestureWiimoteZ": 72.0}


def main() -> None:
    if not UCR.exists():
        raise SystemExit(f"no shared data at {UCR}")
    print("accuracy on the standard split (%), and time of the whole evaluation")
    print(f"{'dataset':<20}{'method':<8}{'acc %':>7}{'eval s':>8}{'us/ex':>9}"
          f"{'target':>8}{'1NN-DTW':>9}{'ROCKET':>8}")
    for name in DATASETS:
        train = read_examples(str(UCR / name / f"{name}_TRAIN.tsv"))
        test = read_examples(str(UCR / name / f"{name}_TEST.tsv"))
        for method in METHODS:
            start = time.perf_counter()
            result = evaluate(method, train.examples, train.labels, test.examples, test.labels)
            elapsed = time.perf_counter() - start
            dtw, rocket = REFERENCE[name]
            print(f"{name:<20}{method:<8}{result['accuracy'] * 100:>7.1f}{elapsed:>8.2f}"
                  f"{result['decision_us']:>9.0f}{TARGET[name]:>8.0f}{dtw:>9.1f}{rocket:>8.1f}")


if __name__ == "__main__":
    main()
