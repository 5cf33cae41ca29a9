"""Study CSV imports against a real server, bounded by what they cost and not only by
their size: too many interfaces, courses, participants, trials of one participant or
rows are refused with the limit and the row named, and nothing is written; a big import
does not lock other writers out; text that a spreadsheet would run as a formula is
exported quoted and comes back exactly."""

from __future__ import annotations

import csv
import io
import threading

import httpx
import pytest

from server.study.csv_format import (
    MAX_COURSES,
    MAX_IMPORT_ROWS,
    MAX_INTERFACES,
    MAX_PARTICIPANTS,
    MAX_TRIALS_PER_PARTICIPANT,
)
from tests.support.server import InProcessServer

HEADER = "participant,interface,course,travel_time_s,counted"


@pytest.fixture(scope="module")
def server(tmp_path_factory, migrated_sqlite):
    """One app served from this process for the module: each test imports into studies
    of its own names."""
    running = InProcessServer(tmp_path_factory.mktemp("import") / "data",
                              template=migrated_sqlite).start(timeout=120)
    yield running
    running.stop()


def api(server: InProcessServer) -> httpx.Client:
    client = server.client(admin=True)
    client.timeout = httpx.Timeout(120.0)
    return client


def refused(server: InProcessServer, study: str, lines: list[str]) -> str:
    with api(server) as c:
        response = c.post(f"/api/study/import?study={study}",
                          content=("\n".join(lines) + "\n").encode())
        assert response.status_code == 422, response.text
        assert not [s for s in c.get("/api/study/studies").json()["studies"]
                    if s["name"] == study], "nothing may be written"
        return response.json()["detail"]


def test_too_many_interfaces_are_refused_at_the_row_that_passes_the_cap(server):
    lines = [HEADER] + [f"P01,i{k},slalom,30,0" for k in range(MAX_INTERFACES + 5)]
    detail = refused(server, "Interfaces", lines)
    assert f"row {MAX_INTERFACES + 1} " in detail
    assert f"{MAX_INTERFACES + 1} interfaces; a study has at most {MAX_INTERFACES}" in detail


def test_too_many_courses_are_refused(server):
    lines = [HEADER] + [f"P01,{'ab'[k % 2]},c{k},30,0" for k in range(MAX_COURSES + 1)]
    detail = refused(server, "Courses", lines)
    assert f"row {MAX_COURSES + 1} " in detail
    assert f"{MAX_COURSES + 1} courses; a study has at most {MAX_COURSES}" in detail


def test_too_many_participants_are_refused(server):
    lines = [HEADER] + [f"P{k:05d},a,s,30,1" for k in range(1, MAX_PARTICIPANTS + 2)]
    detail = refused(server, "Crowd", lines)
    assert f"row {MAX_PARTICIPANTS + 1} " in detail
    assert (f"{MAX_PARTICIPANTS + 1} participants; an import has at most "
            f"{MAX_PARTICIPANTS}") in detail


def test_too_many_trials_of_one_participant_are_refused(server):
    lines = [HEADER] + [f"P01,{'ab'[k % 2]},s,30,0"
                        for k in range(MAX_TRIALS_PER_PARTICIPANT + 1)]
    detail = refused(server, "Marathon", lines)
    assert f"row {MAX_TRIALS_PER_PARTICIPANT + 1} " in detail
    assert f"a participant has at most {MAX_TRIALS_PER_PARTICIPANT}" in detail


def test_too_many_rows_are_refused(server):
    lines = [HEADER] + ["P01,a,s,30,0"] * (MAX_IMPORT_ROWS + 1)
    detail = refused(server, "Rows", lines)
    assert f"more than {MAX_IMPORT_ROWS} rows" in detail


def test_one_participants_thousands_of_trials_import_whole(server):
    lines = ["participant,trial,interface,course,attempt,state,travel_time_s"] + [
        f"P01,{k + 1},{'ab'[k % 2]},s,{k // 2 + 1},aborted,{20 + k % 7}"
        for k in range(MAX_TRIALS_PER_PARTICIPANT)]
    with api(server) as c:
        done = c.post("/api/study/import?study=Long", content="\n".join(lines).encode())
        assert done.status_code == 201, done.text
        assert done.json()["added"] == MAX_TRIALS_PER_PARTICIPANT


def test_writes_go_on_while_a_big_import_runs(server):
    rows = 20_000
    lines = ["participant,trial,interface,course,attempt,travel_time_s,counted"]
    for n in range(rows):
        participant, k = divmod(n, 8)
        lines.append(f"Q{participant:05d},{k + 1},{'ab'[k % 2]},{'st'[k // 2 % 2]},"
                     f"{k // 4 + 1},30.5,{int(k >= 4)}")
    with api(server) as c:
        other = c.post("/api/study/studies", json={"name": "Busy"}).json()
    statuses: list[int] = []
    importing = threading.Event()
    imported: list[httpx.Response] = []

    def run_import() -> None:
        with api(server) as c:
            importing.set()
            imported.append(c.post("/api/study/import?study=Big",
                                   content="\n".join(lines).encode()))

    thread = threading.Thread(target=run_import)
    thread.start()
    importing.wait()
    with api(server) as c:
        # Participant adds (a write like pairing's or a trial's) all through the import.
        while thread.is_alive() or not statuses:
            statuses.append(c.post(f"/api/study/studies/{other['id']}/participants",
                                   json={}).status_code)
    thread.join()
    assert imported[0].status_code == 201, imported[0].text
    assert imported[0].json()["added"] == rows
    assert len(statuses) >= 2 and set(statuses) == {201}, statuses


def test_formula_text_is_exported_quoted_and_imports_back_exactly(server):
    notes = ["=HYPERLINK(\"http://evil\",\"x\")", "+1", "-2", "@SUM(A1)", "'=kept", "fine"]
    with api(server) as c:
        study = c.post("/api/study/studies", json={"name": "Formula"}).json()
        participant = c.post(f"/api/study/studies/{study['id']}/participants",
                             json={}).json()
        trials = c.get(f"/api/study/participants/{participant['id']}/run-sheet"
                       ).json()["trials"]
        for trial, note in zip(trials, notes, strict=False):
            assert c.patch(f"/api/study/trials/{trial['id']}",
                           json={"notes": note}).status_code == 200
        text = c.get(f"/api/study/studies/{study['id']}/export?format=long").text
        cells = list(csv.DictReader(io.StringIO(text, newline="")))
        written = [row["notes"] for row in cells][:len(notes)]
        assert written == ["'" + n if n[0] in "=+-@" or n.startswith("'=") else n
                           for n in notes]
        copy = c.post("/api/study/import?study=Formula_copy", content=text.encode())
        assert copy.status_code == 201, copy.text
        copy_id = copy.json()["study"]["id"]
        [copied] = c.get(f"/api/study/studies/{copy_id}/participants").json()["participants"]
        stored = [t["notes"] for t in c.get(
            f"/api/study/participants/{copied['id']}/run-sheet").json()["trials"]]
        assert stored[:len(notes)] == notes
        again = c.get(f"/api/study/studies/{copy_id}/export?format=long")
        back = list(csv.DictReader(io.StringIO(again.text, newline="")))
        assert [row["notes"] for row in back] == [row["notes"] for row in cells]
