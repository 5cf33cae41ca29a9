"""Labelled gesture examples from files: the UCR/UEA archive's TSV and .ts, and
WristPilot's CSV.

This module reads files (it is the edge of the recognition core): everything it returns
is plain arrays. Every problem is a DatasetError whose message names the file, the line
and what is wrong; nothing is returned half-read.

- UCR TSV: one example per line, the label first, then one axis's values, NaN padding
  at the end. A multi-axis dataset is one file per axis with aligned rows (same labels
  in the same order), given together: each example becomes (length, axes). Files whose
  rows mostly differ in length are refused: they share labels, not recordings.
- UEA/UCR .ts (the archive's other format, sktime's and aeon's): @-headers, then @data
  and one example per line, its dimensions separated by ':' and each one's values by
  ',', the class label last; '?' is a missing value (padding at the end). A multi-axis
  dataset is one file. Time-stamped series and regression targets are refused.
- Labels, in either: numbers as the archive writes them ("1.0" and "1" are one class),
  anything else (the UEA's "Badminton", say) as it is.
- ARFF (the archive's third format, Weka's): `%` comments, @relation, @attribute lines
  and @data. Univariate: one numeric attribute per time point, then the class, a nominal
  attribute; '?' is a missing value (padding at the end). Multivariate (the UEA's
  relational form): one relational attribute whose inner numeric attributes are the time
  points, then the class; each example is one quoted value holding its dimensions
  separated by '\\n', then its label. A multi-axis dataset is one file. Sparse data,
  string or date attributes and numeric (regression) targets are refused. Read here, not
  with scipy.io.arff: it parses the relational form but silently drops values beyond
  the declared attributes, misreads quoted nominal values after ", " and reports no
  line.
- WristPilot CSV (recording export): header `example,label,t_ms,ax,ay,az,gx,gy,gz`,
  one row per sample; an example's samples are resampled to a fixed rate.

Any other file (by its suffix) is refused with the list of the formats read (FORMATS).
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from server.csv_cells import read_text
from server.sensing.ranges import MAX_ACCEL, MAX_RATE
from server.sensing.resample import FixedRateResampler

CSV_COLUMNS = ("example", "label", "t_ms", "ax", "ay", "az", "gx", "gy", "gz")
AXIS_SUFFIXES = (".tsv", ".txt", "")  # "": the 2015 archive's files have no suffix
FORMATS = ("UCR/UEA TSV axis files (.tsv or .txt, comma-separated for several axes)",
           "one UEA .ts file", "one ARFF file (.arff: univariate, or multivariate in the "
           "relational form)", "one WristPilot recordings .csv")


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


def _label_text(field: str) -> str | None:
    """A label field as a class name (None when it is a number that is not finite)."""
    try:
        value = float(field)
    except ValueError:
        return field
    if not math.isfinite(value):
        return None
    return str(int(value)) if value.is_integer() else str(value)


def _series(where: str, fields: list[str]) -> np.ndarray:
    """One axis of one example from its value fields: trailing missing values ('NaN',
    '?') are padding; a missing value inside, or one that is not a number, is an error."""
    values = []
    for field in fields:
        try:
            values.append(math.nan if field == "?" else float(field))
        except ValueError:
            raise DatasetError(f"{where}: not a number: {field[:20]!r}") from None
    data = np.array(values)
    finite = np.nonzero(~np.isnan(data))[0]
    if finite.size < 2:
        raise DatasetError(f"{where}: fewer than two values")
    data = data[: finite[-1] + 1]
    if np.isnan(data).any() or np.isinf(data).any():
        raise DatasetError(f"{where}: NaN, ? or infinity inside the series (missing values "
                           "are accepted only as padding at its end)")
    return data


def _read_text(path: Path) -> str:
    try:
        return Path(path).read_text()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise DatasetError(f"{path}: not a text file") from None


def read_ucr_axis(path: Path) -> tuple[list[str], list[np.ndarray]]:
    labels, series = [], []
    for number, line in enumerate(_read_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        fields = line.replace(",", " ").split()  # tabs (the archive), commas or spaces
        if len(fields) < 3:
            raise DatasetError(f"{path}:{number}: a label and at least two values needed")
        label = _label_text(fields[0])
        if label is None:
            raise DatasetError(f"{path}:{number}: the label is NaN or infinite")
        series.append(_series(f"{path}:{number}", fields[1:]))
        labels.append(label)
    if not labels:
        raise DatasetError(f"{path}: no examples")
    return labels, series


def _ts_headers(path: Path, lines: list[str]) -> tuple[int, set[str] | None]:
    """(index of the first data line, the labels @classLabel declares, if it lists any)."""
    declared = None
    for index, line in enumerate(lines):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        if not text.startswith("@"):
            raise DatasetError(f"{path}:{index + 1}: data before the @data line")
        key, _, rest = text[1:].partition(" ")
        key, words = key.lower(), rest.split()
        flag = words[0].lower() if words else ""
        if key == "data":
            return index + 1, declared
        if key == "timestamps" and flag == "true":
            raise DatasetError(f"{path}:{index + 1}: time-stamped series are not supported; "
                               "give the values at a fixed rate")
        if key == "targetlabel" and flag == "true":
            raise DatasetError(f"{path}:{index + 1}: a regression target (@targetLabel), "
                               "not class labels")
        if key == "classlabel":
            if flag != "true":
                raise DatasetError(f"{path}:{index + 1}: @classLabel false: the examples "
                                   "must be labelled")
            # A NaN or infinite word names no label (and no label is ever None).
            texts = [_label_text(w) for w in words[1:]]
            declared = {t for t in texts if t is not None} if texts else None
    raise DatasetError(f"{path}: no @data line: not a .ts file")


def read_ts(path: Path) -> LabelledExamples:
    """A .ts file (module notes) -> examples of shape (length, dimensions)."""
    lines = _read_text(path).splitlines()
    first, declared = _ts_headers(path, lines)
    labels: list[str] = []
    examples: list[np.ndarray] = []
    dimensions = None
    for number, line in enumerate(lines[first:], start=first + 1):
        if not line.strip():
            continue
        *parts, label_field = line.strip().split(":")
        where = f"{path}:{number}"
        if not parts:
            raise DatasetError(f"{where}: dimensions and a label separated by ':' needed")
        if dimensions is None:
            dimensions = len(parts)
        elif len(parts) != dimensions:
            raise DatasetError(f"{where}: {len(parts)} dimension(s), the first example has "
                               f"{dimensions}")
        label = _label_text(label_field.strip())
        if label is None or (declared is not None and label not in declared):
            raise DatasetError(f"{where}: label {label_field.strip()[:20]!r} is not one "
                               "@classLabel declares")
        axes = [_series(f"{where}: dimension {d + 1}", [v.strip() for v in part.split(",")])
                for d, part in enumerate(parts)]
        lengths = {len(a) for a in axes}
        if len(lengths) > 1:
            raise DatasetError(f"{where}: its dimensions have different lengths "
                               f"({', '.join(str(len(a)) for a in axes)})")
        labels.append(label)
        examples.append(np.column_stack(axes))
    if not labels:
        raise DatasetError(f"{path}: no examples after @data")
    return LabelledExamples(examples, labels, str(path))


# ARFF ------------------------------------------------------------------------------------

# A quoted ARFF value ('...' or "...", backslash escapes inside), then a comma or the end.
_QUOTED = re.compile(r"""\s*(?:'((?:[^'\\]|\\.)*)'|"((?:[^"\\]|\\.)*)")\s*(,|$)""", re.S)
_ESCAPE = re.compile(r"\\(.)", re.S)
_ESCAPED = {"n": "\n", "t": "\t", "r": "\r"}
_NUMERIC = ("numeric", "real", "integer")


def _arff_values(where: str, text: str) -> list[str]:
    """The comma-separated values of an ARFF line (or of a nominal attribute's braces),
    unquoted and unescaped, surrounding spaces trimmed."""
    values: list[str] = []
    i = 0
    while True:
        quoted = _QUOTED.match(text, i)
        if quoted:
            body = quoted.group(1) if quoted.group(1) is not None else quoted.group(2)
            values.append(_ESCAPE.sub(lambda m: _ESCAPED.get(m.group(1), m.group(1)), body))
            i = quoted.end()
            if not quoted.group(3):
                return values
            continue
        comma = text.find(",", i)
        value = (text[i:] if comma < 0 else text[i:comma]).strip()
        if value[:1] in ("'", '"'):
            raise DatasetError(f"{where}: a quoted value is not closed, or is followed by "
                               f"something other than a comma: {value[:20]!r}")
        values.append(value)
        if comma < 0:
            return values
        i = comma + 1


def _arff_attribute(where: str, text: str) -> tuple[str, str]:
    """(name, type text) of an @attribute line's rest; the name may be quoted."""
    text = text.strip()
    if text[:1] in ("'", '"'):
        close = text.find(text[0], 1)
        if close < 0:
            raise DatasetError(f"{where}: the attribute's quoted name is not closed")
        return text[1:close], text[close + 1:].strip()
    name, _, kind = text.partition(" ")
    return name, kind.strip()


@dataclass
class _ArffHeader:
    first: int  # index of the first line after @data
    values: int  # time points per dimension: the numeric attributes (inner ones if relational)
    relational: bool
    classes: set[str]


def _arff_headers(path: Path, lines: list[str]) -> _ArffHeader:
    """The header of an ARFF file of one of the two forms read (module notes)."""
    top: list[tuple[int, str, str]] = []  # (line number, name, kind)
    inner = 0
    inside: str | None = None  # the relational attribute being declared
    classes: set[str] = set()
    for index, line in enumerate(lines):
        text = line.strip()
        if not text or text.startswith("%"):
            continue
        where = f"{path}:{index + 1}"
        if not text.startswith("@"):
            raise DatasetError(f"{where}: data before the @data line")
        key, _, rest = text[1:].replace("\t", " ").partition(" ")
        key = key.lower()
        if key == "relation":
            continue
        if key == "end":
            if inside is None:
                raise DatasetError(f"{where}: @end without a relational attribute to end")
            inside = None
            continue
        if key == "data":
            if inside is not None:
                raise DatasetError(f"{where}: @data before @end {inside}")
            return _arff_form(path, top, inner, classes, index + 1)
        if key != "attribute":
            raise DatasetError(f"{where}: unknown header @{key}")
        name, kind_text = _arff_attribute(where, rest)
        if kind_text.startswith("{"):
            if not kind_text.endswith("}"):
                raise DatasetError(f"{where}: nominal values must end with '}}'")
            kind = "nominal"
        else:
            kind = kind_text.split(" ")[0].lower()
        if inside is not None:
            if kind not in _NUMERIC:
                raise DatasetError(f"{where}: the relational attribute {inside}'s attributes "
                                   f"must be numeric (time points), {name} is {kind}")
            inner += 1
            continue
        if kind not in (*_NUMERIC, "nominal", "relational"):
            raise DatasetError(f"{where}: attribute {name}: type {kind or '(none)'} is not "
                               "read; numeric, nominal (the class) and relational are")
        if kind == "relational":
            inside = name
        if kind == "nominal":
            declared = [_label_text(v) for v in _arff_values(where, kind_text[1:-1])]
            classes = {v for v in declared if v}
        top.append((index + 1, name, "numeric" if kind in _NUMERIC else kind))
    raise DatasetError(f"{path}: no @data line: not an ARFF file")


def _arff_form(path: Path, top: list[tuple[int, str, str]], inner: int, classes: set[str],
               first: int) -> _ArffHeader:
    """Which form the attributes make: numeric time points then the class, or one
    relational attribute then the class."""
    if not top:
        raise DatasetError(f"{path}: no @attribute lines")
    number, name, kind = top[-1]
    if kind == "numeric":
        raise DatasetError(f"{path}:{number}: the last attribute, {name}, is numeric: a "
                           "regression target, not class labels (the class is the last "
                           "attribute, nominal)")
    if kind != "nominal":
        raise DatasetError(f"{path}:{number}: the last attribute, {name}, must be the "
                           "class: nominal, {label1,label2,...}")
    if not classes:
        raise DatasetError(f"{path}:{number}: the class attribute {name} declares no labels")
    kinds = [k for _, _, k in top[:-1]]
    if kinds == ["relational"]:
        if inner < 2:
            raise DatasetError(f"{path}:{top[0][0]}: the relational attribute has {inner} "
                               "time point(s); at least two are needed")
        return _ArffHeader(first, inner, True, classes)
    if "relational" in kinds or "nominal" in kinds:
        relational = "relational" in kinds
        odd = next(t for i, t in enumerate(top[:-1]) if (i > 0 or t[2] != "relational")
                   and (relational or t[2] != "numeric"))
        raise DatasetError(f"{path}:{odd[0]}: attribute {odd[1]}: read are numeric time "
                           "points then the class, or one relational attribute then the "
                           "class")
    if len(kinds) < 2:
        raise DatasetError(f"{path}: {len(kinds)} numeric attribute(s) before the class; "
                           "at least two time points are needed")
    return _ArffHeader(first, len(kinds), False, classes)


def _arff_text(path: Path) -> str:
    """The file's text: UTF-8, or Latin-1 for a file that is text but not UTF-8 (the
    archive has comments that are not)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        if b"\0" in data:
            raise DatasetError(f"{path}: not a text file") from None
        return data.decode("latin-1")


def read_arff(path: Path) -> LabelledExamples:
    """An ARFF file (module notes) -> examples of shape (length, dimensions)."""
    lines = _arff_text(path).splitlines()
    header = _arff_headers(path, lines)
    labels: list[str] = []
    examples: list[np.ndarray] = []
    dimensions = None
    for number, line in enumerate(lines[header.first:], start=header.first + 1):
        text = line.strip()
        if not text or text.startswith("%"):
            continue
        where = f"{path}:{number}"
        if text.startswith("{"):
            raise DatasetError(f"{where}: sparse ARFF data is not read")
        fields = _arff_values(where, text)
        expected = 2 if header.relational else header.values + 1
        if len(fields) != expected:
            declared = ("one relational value and the class" if header.relational
                        else f"{header.values} values and the class")
            raise DatasetError(f"{where}: {len(fields)} fields, the header declares "
                               f"{declared}")
        if header.relational:
            parts = [part.split(",") for part in fields[0].split("\n")]
        else:
            parts = [fields[:-1]]
        if dimensions is None:
            dimensions = len(parts)
        elif len(parts) != dimensions:
            raise DatasetError(f"{where}: {len(parts)} dimension(s), the first example has "
                               f"{dimensions}")
        axes = []
        for d, part in enumerate(parts):
            inside = f"{where}: dimension {d + 1}" if header.relational else where
            if len(part) != header.values:
                raise DatasetError(f"{inside}: {len(part)} values, the relational attribute "
                                   f"declares {header.values} time points (pad with ?)")
            axes.append(_series(inside, [v.strip() for v in part]))
        if len({len(a) for a in axes}) > 1:
            raise DatasetError(f"{where}: its dimensions have different lengths "
                               f"({', '.join(str(len(a)) for a in axes)})")
        if fields[-1] == "?":
            raise DatasetError(f"{where}: the class is missing ('?')")
        label = _label_text(fields[-1])
        if label is None or label not in header.classes:
            raise DatasetError(f"{where}: label {fields[-1][:20]!r} is not one the class "
                               "attribute declares")
        labels.append(label)
        examples.append(np.column_stack(axes))
    if not labels:
        raise DatasetError(f"{path}: no examples after @data")
    return LabelledExamples(examples, labels, str(path))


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
    twice = [c for c in CSV_COLUMNS if header.count(c) > 1]
    if twice:
        raise DatasetError(f"{source}: column(s) {', '.join(twice)} appear more than once")
    index = [header.index(c) for c in CSV_COLUMNS]
    rows: dict[str, tuple[str, list[list[float]]]] = {}
    for number, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) < len(header):
            raise DatasetError(f"{source}:{number}: {len(row)} fields, header has "
                               f"{len(header)}")
        example, label = (read_text(row[index[0]].strip()),
                          read_text(row[index[1]].strip()))
        if not example or not label:
            raise DatasetError(f"{source}:{number}: example and label must not be empty")
        try:
            values = [float(row[i]) for i in index[2:]]
        except ValueError:
            raise DatasetError(f"{source}:{number}: t_ms and the six channels must be "
                               "numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise DatasetError(f"{source}:{number}: NaN or infinity")
        for column, value, limit, unit in (
                *((c, v, MAX_ACCEL, "m/s^2") for c, v in zip(("ax", "ay", "az"), values[1:4],
                                                              strict=True)),
                *((c, v, MAX_RATE, "rad/s") for c, v in zip(("gx", "gy", "gz"), values[4:],
                                                             strict=True))):
            if abs(value) > limit:
                raise DatasetError(f"{source}:{number}: {column} {value:g} {unit} is beyond "
                                   f"a watch's range ({limit:g}): not SI units?")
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
        if samples[-1][0] <= samples[0][0]:
            raise DatasetError(f"{source}: example {example}: all its samples have the same "
                               "t_ms (a duration is needed)")
    return [(example, label, samples) for example, (label, samples) in rows.items()]


def resample_rows(rows: list[list[float]], rate_hz: float = 50.0) -> np.ndarray:
    """(n, 6) fixed-rate samples from rows of (t_ms, six channels)."""
    resampler = FixedRateResampler(rate_hz, 6, max_gap=math.inf)
    return np.array([values for r in rows for _, values in resampler.push(r[0] / 1000.0,
                                                                           r[1:])])


def read_recordings_csv(path: Path, rate_hz: float = 50.0) -> LabelledExamples:
    """WristPilot's CSV export: samples of labelled examples, resampled to rate_hz."""
    parsed = parse_recordings_csv(_read_text(path), str(path))
    return LabelledExamples([resample_rows(rows, rate_hz) for _, _, rows in parsed],
                            [label for _, label, _ in parsed], str(path))


def read_examples(spec: str, rate_hz: float = 50.0) -> LabelledExamples:
    """A comma-separated list of UCR axis files (.tsv/.txt), or one .ts, .arff or
    recordings .csv file; any other suffix is refused with the formats read."""
    paths = [Path(p) for p in spec.split(",") if p]
    if not paths:
        raise DatasetError("no file given")
    single = {".csv": read_recordings_csv, ".ts": lambda p, _: read_ts(p),
              ".arff": lambda p, _: read_arff(p)}
    for path in paths:
        suffix = path.suffix.lower()
        if suffix not in single and suffix not in AXIS_SUFFIXES:
            raise DatasetError(f"{path}: {suffix} files are not read; the formats read are "
                               + "; ".join(FORMATS))
    suffixes = {p.suffix.lower() for p in paths}
    if len(paths) == 1 and paths[0].suffix.lower() in single:
        return single[paths[0].suffix.lower()](paths[0], rate_hz)
    if suffixes & set(single):
        raise DatasetError("give one recordings .csv, one .arff file, one .ts file, or UCR "
                           "axis files; not several of them")
    return read_ucr(paths)
