"""Labelled gesture examples from files: the UCR/UEA archive's TSV and WristPilot's CSV.

This module reads files (it is the edge of the recognition core): everything it returns
is plain arrays. Every problem is a DatasetError whose message names the file, the line
and what is wrong; nothing is returned half-read.

- UCR TSV: one example per line, the label first, then one axis's values, NaN padding
  at the end. A multi-axis dataset is one file per axis with aligned rows (same labels
  in the same order), given together: each example becomes (length, axes). Files whose
  rows mostly differ in length are refused: they share labels, not recordings.
- WristPilot CSV (recording export): header `example,label,t_ms,ax,ay,az,gx,gy,gz`,
  one row per sample; an example's samples are resampled to a fixed rate.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from server.sensing.resample import FixedRateResampler

CSV_COLUMNS = ("example", "label", "t_ms", "ax", "ay", "az", "gx", "gy", "gz")


class DatasetError(ValueError):
    pass


@dataclass
class LabelledExamples:
    examples: list[np.ndarray]  # each (length, channels)
    labels: list[str]
    source: str

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def channels(self) -> int:
        return int(self.examples[0].shape[1]) if self.examples else 0


def _label_text(value: float | str) -> str:
    if isinstance(value, str):
        return value
    return str(int(value)) if float(value).is_integer() else str(value)


def read_ucr_axis(path: Path) -> tuple[list[str], list[np.ndarray]]:
    labels, series = [], []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc.strerror}") from None
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        fields = line.replace(",", " ").split()  # tabs (the archive), commas or spaces
        try:
            values = [float(v) for v in fields]
        except ValueError:
            raise DatasetError(f"{path}:{number}: not a number in {line[:40]!r}") from None
        if len(values) < 3:
            raise DatasetError(f"{path}:{number}: a label and at least two values needed")
        data = np.array(values[1:])
        # Trailing NaNs are padding; a NaN inside the series is an error.
        finite = np.nonzero(~np.isnan(data))[0]
        if finite.size < 2:
            raise DatasetError(f"{path}:{number}: fewer than two values")
        data = data[: finite[-1] + 1]
        if np.isnan(data).any() or np.isinf(data).any():
            raise DatasetError(f"{path}:{number}: NaN or infinity inside the series")
        labels.append(_label_text(values[0]))
        series.append(data)
    if not labels:
        raise DatasetError(f"{path}: no examples")
    return labels, series


def read_ucr(paths: list[Path]) -> LabelledExamples:
    """One or more aligned axis files -> examples of shape (length, axes)."""
    axes = [read_ucr_axis(p) for p in paths]
    labels = axes[0][0]
    for path, (other_labels, _) in zip(paths[1:], axes[1:], strict=True):
        if len(other_labels) != len(labels):
            raise DatasetError(f"{path}: {len(other_labels)} examples, but {paths[0]} has "
                               f"{len(labels)}: axis files must have aligned rows")
        for row, (a, b) in enumerate(zip(labels, other_labels, strict=True), start=1):
            if a != b:
                raise DatasetError(f"{path}:{row}: label {b} where {paths[0]} has {a}: "
                                   "axis files must have aligned rows")
    # The axes of one recording have one length; files whose rows mostly differ in length
    # hold different recordings row by row, even with the same labels.
    for path, (_, series) in zip(paths[1:], axes[1:], strict=True):
        differ = sum(len(a) != len(b) for a, b in zip(axes[0][1], series, strict=True))
        if differ > len(labels) / 2:
            raise DatasetError(f"{path}: {differ} of {len(labels)} rows differ in length from "
                               f"{paths[0]}'s: axis files must have aligned rows (the "
                               "archive's AllGestureWiimoteX/Y/Z files, for one, do not)")
    examples = []
    for row in range(len(labels)):
        parts = [series[row] for _, series in axes]
        length = min(len(p) for p in parts)
        examples.append(np.column_stack([p[:length] for p in parts]))
    return LabelledExamples(examples, list(labels), ",".join(str(p) for p in paths))


def parse_recordings_csv(text: str, source: str = "CSV"
                         ) -> list[tuple[str, str, list[list[float]]]]:
    """(example, label, rows of t_ms and six channels) per example, in file order."""
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header is None:
        raise DatasetError(f"{source}: empty file")
    header = [h.strip() for h in header]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise DatasetError(f"{source}: missing column(s) {', '.join(missing)}; expected "
                           f"{','.join(CSV_COLUMNS)}")
    index = [header.index(c) for c in CSV_COLUMNS]
    rows: dict[str, tuple[str, list[list[float]]]] = {}
    for number, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) < len(header):
            raise DatasetError(f"{source}:{number}: {len(row)} fields, header has "
                               f"{len(header)}")
        example, label = row[index[0]].strip(), row[index[1]].strip()
        if not example or not label:
            raise DatasetError(f"{source}:{number}: example and label must not be empty")
        try:
            values = [float(row[i]) for i in index[2:]]
        except ValueError:
            raise DatasetError(f"{source}:{number}: t_ms and the six channels must be "
                               "numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise DatasetError(f"{source}:{number}: NaN or infinity")
        known = rows.setdefault(example, (label, []))
        if known[0] != label:
            raise DatasetError(f"{source}:{number}: example {example} has two labels, "
                               f"{known[0]} and {label}")
        if known[1] and values[0] < known[1][-1][0]:
            raise DatasetError(f"{source}:{number}: t_ms goes backwards in example "
                               f"{example}")
        known[1].append(values)
    if not rows:
        raise DatasetError(f"{source}: no samples")
    for example, (_, samples) in rows.items():
        if len(samples) < 3:
            raise DatasetError(f"{source}: example {example} has only {len(samples)} "
                               "samples")
    return [(example, label, samples) for example, (label, samples) in rows.items()]


def resample_rows(rows: list[list[float]], rate_hz: float = 50.0) -> np.ndarray:
    """(n, 6) fixed-rate samples from rows of (t_ms, six channels)."""
    resampler = FixedRateResampler(rate_hz, 6, max_gap=math.inf)
    return np.array([values for r in rows for _, values in resampler.push(r[0] / 1000.0,
                                                                           r[1:])])


def read_recordings_csv(path: Path, rate_hz: float = 50.0) -> LabelledExamples:
    """WristPilot's CSV export: samples of labelled examples, resampled to rate_hz."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc.strerror}") from None
    parsed = parse_recordings_csv(text, str(path))
    return LabelledExamples([resample_rows(rows, rate_hz) for _, _, rows in parsed],
                            [label for _, label, _ in parsed], str(path))


def read_examples(spec: str, rate_hz: float = 50.0) -> LabelledExamples:
    """A comma-separated list of UCR axis files (.tsv/.txt), or one recordings .csv."""
    paths = [Path(p) for p in spec.split(",") if p]
    if not paths:
        raise DatasetError("no file given")
    if len(paths) == 1 and paths[0].suffix.lower() == ".csv":
        return read_recordings_csv(paths[0], rate_hz)
    if any(p.suffix.lower() == ".csv" for p in paths):
        raise DatasetError("give one recordings .csv, or UCR axis files, not both")
    return read_ucr(paths)
