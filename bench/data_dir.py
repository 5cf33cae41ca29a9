"""Where the recognition benchmarks read the UCR archive's gesture recordings.

`--data-dir DIR` (or WRISTPILOT_BENCH_DATA) names a folder laid out as the archive is
(`NAME/NAME_TRAIN.tsv`, `NAME/NAME_TEST.tsv`); the default is the copy in the repository,
tests/data/ucr, which holds the two GesturePebble sets whole and only a subset of the
Wiimote ones (tests/data/README.md), so the Wiimote rows need the full archive. A set
whose files are not in the folder is skipped and named; a folder that does not exist is
an error naming it.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

IN_REPO = Path(__file__).resolve().parents[1] / "tests" / "data" / "ucr"
ENVIRONMENT = "WRISTPILOT_BENCH_DATA"


def default() -> Path:
    """The folder WRISTPILOT_BENCH_DATA names, else the in-repository copy."""
    return Path(os.environ.get(ENVIRONMENT) or IN_REPO)


def add_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data-dir", type=Path, default=None,
                        help=f"folder of UCR archive sets (NAME/NAME_TRAIN.tsv, ...); default "
                             f"${ENVIRONMENT}, else the repository's copy {IN_REPO}")


def resolve(data_dir: Path | str | None) -> Path:
    """The data folder to read, or SystemExit naming the one that is missing."""
    root = Path(data_dir) if data_dir is not None else default()
    if not root.is_dir():
        raise SystemExit(f"no UCR data folder at {root} (give --data-dir or "
                         f"{ENVIRONMENT} a folder laid out as NAME/NAME_TRAIN.tsv)")
    return root


def missing(root: Path, names: tuple[str, ...]) -> list[Path]:
    """The train and test files of the sets `names` that are not under root."""
    return [root / name / f"{name}_{split}.tsv" for name in names
            for split in ("TRAIN", "TEST") if not (root / name / f"{name}_{split}.tsv").is_file()]


def report_skipped(root: Path, name: str, absent: list[Path]) -> None:
    why = (" (the repository's copy holds a subset of the archive; give --data-dir the "
           "full archive to run it)" if root.resolve() == IN_REPO else "")
    print(f"skipped {name}: no {', '.join(str(p) for p in absent)}{why}")
