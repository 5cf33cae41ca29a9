"""Sums a WRISTPILOT_COUNT_STARTS file (tests/conftest.py) per test file: how many
`server.cli` subprocesses (by command) and in-process servers each file started.

    python -m tests.support.server_starts FILE
"""

from __future__ import annotations

import sys
from collections import Counter, defaultdict
from pathlib import Path


def summarise(path: Path) -> dict[str, Counter[str]]:
    """{test file: Counter({"process serve": n, "process user": m, "in-process serve": k})}."""
    per_file: dict[str, Counter[str]] = defaultdict(Counter)
    for line in path.read_text().splitlines():
        parts = line.split("\t")
        if len(parts) != 3:
            raise ValueError(f"{path}: not a start line (kind, command, test): {line!r}")
        kind, command, test = parts
        per_file[test.split("::", 1)[0]][f"{kind} {command}"] += 1
    return per_file


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m tests.support.server_starts FILE", file=sys.stderr)
        return 2
    for name, counts in sorted(summarise(Path(argv[0])).items()):
        print(name, ", ".join(f"{what}: {n}" for what, n in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
