"""`wristpilot study import | export | report`: a long CSV in, the paper's statistics out
(checked against scipy computed here), exports that re-import to the same report, and bad
files refused whole with the row and column named."""

from __future__ import annotations

import csv
import io
import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tests.support.cli import run_process

WATCH = {"slalom": [41.2, 38.5, 52.0, 35.1, 44.8, 39.9],
         "targets": [61.0, 55.5, 70.2, 58.3, 66.1, 59.0]}
REMOTE = {"slalom": [48.0, 36.0, 60.5, 42.2, 47.0, 51.3],
          "targets": [65.5, 61.0, 69.0, 64.8, 72.3, 60.1]}
PINS = [0, 1, 0, 2, 1, 0]


@pytest.fixture
def wristpilot(cli) -> Callable[..., subprocess.CompletedProcess[str]]:
    """wristpilot(ARGS, data_dir=D): `wristpilot ARGS --data-dir D` in this process (the
    first import below is a real subprocess: the command as a shell runs it)."""
    def run(*args: str, data_dir: Path) -> subprocess.CompletedProcess[str]:
        return cli(*args, "--data-dir", str(data_dir))
    return run


def long_csv() -> str:
    lines = ["participant,interface,course,travel_time_s,pins"]
    for course in ("slalom", "targets"):
        for i in range(6):
            lines.append(f"P{i + 1:02d},smartwatch,{course},{WATCH[course][i]},{PINS[i]}")
            lines.append(f"P{i + 1:02d},remote,{course},{REMOTE[course][i]},0")
    return "\n".join(lines) + "\n"


def test_import_then_report_gives_the_paper_statistics(tmp_path, wristpilot):
    data = tmp_path / "data"
    source = tmp_path / "trials.csv"
    source.write_text(long_csv())
    imported = run_process("study", "import", str(source), "--study", "Villani",
                           "--data-dir", str(data))
    assert imported.returncode == 0, imported.stderr
    assert "24 trials added" in imported.stdout
    out = tmp_path / "report.json"
    report = wristpilot("study", "report", "--study", "Villani", "--json", str(out),
                        data_dir=data)
    assert report.returncode == 0, report.stderr
    assert "slalom" in report.stdout and "Mean" in report.stdout
    result = json.loads(out.read_text())
    overall_faster = 0
    for course in ("slalom", "targets"):
        watch = np.array(WATCH[course]) + 5.0 * np.array(PINS)
        remote = np.array(REMOTE[course])
        c = result["courses"][course]
        assert c["n_pairs"] == 6
        assert c["interfaces"]["smartwatch"]["mean_total_s"] == pytest.approx(watch.mean())
        assert c["interfaces"]["smartwatch"]["mean_travel_s"] == pytest.approx(
            np.mean(WATCH[course]))
        assert c["interfaces"]["remote"]["mean_total_s"] == pytest.approx(remote.mean())
        t = stats.ttest_rel(watch, remote)
        assert c["paired_t"]["t"] == pytest.approx(t.statistic)
        assert c["paired_t"]["p"] == pytest.approx(t.pvalue)
        assert c["wilcoxon"]["p"] == pytest.approx(stats.wilcoxon(watch, remote).pvalue)
        diff = watch - remote
        assert c["cohen_dz"] == pytest.approx(diff.mean() / diff.std(ddof=1))
        assert c["reduction"] == pytest.approx(1 - watch.mean() / remote.mean())
        faster = int(np.sum(watch < remote))
        overall_faster += faster
        assert c["share_faster"]["smartwatch"] == pytest.approx(faster / 6)
        assert c["share_faster"]["remote"] == pytest.approx(np.sum(remote < watch) / 6)
    assert result["overall"]["share_faster"]["smartwatch"] == pytest.approx(overall_faster / 12)

    # Export long, import into another study: the report is the same.
    exported = tmp_path / "export.csv"
    done = wristpilot("study", "export", "--study", "Villani", "--format", "long", "-o",
                      str(exported), data_dir=data)
    assert done.returncode == 0, done.stderr
    again = wristpilot("study", "import", str(exported), "--study", "Copy", data_dir=data)
    assert again.returncode == 0, again.stderr
    copy_json = tmp_path / "copy.json"
    wristpilot("study", "report", "--study", "Copy", "--json", str(copy_json), data_dir=data)
    copy = json.loads(copy_json.read_text())
    assert copy["courses"] == result["courses"] and copy["overall"] == result["overall"]
    wide = wristpilot("study", "export", "--study", "Villani", "--format", "wide",
                      data_dir=data)
    assert wide.returncode == 0 and "Mean" in wide.stdout and "P06" in wide.stdout


def test_bad_files_are_refused_with_row_and_column_and_nothing_is_saved(tmp_path,
                                                                        wristpilot):
    data = tmp_path / "data"
    bad = tmp_path / "bad.csv"
    bad.write_text(long_csv().replace("P03,remote,slalom,60.5,0", "P03,remote,slalom,-60.5,0"))
    result = wristpilot("study", "import", str(bad), "--study", "Villani", data_dir=data)
    assert result.returncode == 2
    assert "travel_time_s" in result.stderr and "row" in result.stderr
    missing = wristpilot("study", "report", "--study", "Villani", data_dir=data)
    assert missing.returncode == 2 and "no study called 'Villani'" in missing.stderr
    absent = wristpilot("study", "import", str(tmp_path / "nope.csv"), "--study", "V",
                        data_dir=data)
    assert absent.returncode == 2 and "nope.csv" in absent.stderr


def test_the_cli_keeps_line_ends_inside_notes_and_refuses_identities_in_wide(tmp_path,
                                                                            wristpilot):
    data = tmp_path / "data"
    source = tmp_path / "notes.csv"
    notes = "first line\r\nsecond\rthird\n"
    source.write_bytes(("participant,interface,course,travel_time_s,notes\r\n"
                        "P01,smartwatch,slalom,30.5,\"" + notes + "\"\r\n"
                        "P01,remote,slalom,33.0,\r\n").encode())
    imported = wristpilot("study", "import", str(source), "--study", "Ends", data_dir=data)
    assert imported.returncode == 0, imported.stderr
    out = tmp_path / "back.csv"
    exported = wristpilot("study", "export", "--study", "Ends", "-o", str(out), data_dir=data)
    assert exported.returncode == 0, exported.stderr
    rows = list(csv.DictReader(io.StringIO(out.read_bytes().decode(), newline="")))
    assert [row["notes"] for row in rows] == [notes, ""]
    assert rows[0]["study_interfaces"] == "smartwatch remote"
    wide = wristpilot("study", "export", "--study", "Ends", "--format", "wide",
                      "--include-identities", data_dir=data)
    assert wide.returncode == 2
    assert "--include-identities: only the long format" in wide.stderr
