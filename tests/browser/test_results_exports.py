"""The Results page's downloads in real Chromium: besides the long and wide CSV, the
questionnaire items, the audit trail and the codebook, each under the server's file
name and with its own header."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from playwright.sync_api import expect

from tests.support.pages import open_console

STUDY = "Export study"
TRIALS = ("participant,interface,course,travel_time_s,pins\n"
          "P01,smartwatch,slalom,31.5,1\nP01,remote,slalom,42.0,0\n")


def test_results_page_downloads_items_audit_and_codebook(browser, server):
    with server.client(admin=True) as api:
        imported = api.post("/api/study/import", params={"study": STUDY},
                            content=TRIALS.encode())
        assert imported.status_code == 201, imported.text
        study_id = imported.json()["study"]["id"]
        participant = api.get(f"/api/study/studies/{study_id}/participants"
                              ).json()["participants"][0]
        answered = api.post(f"/api/study/participants/{participant['id']}/questionnaires",
                            json={"interface": "smartwatch", "instrument": "sus",
                                  "answers": {"items": [4, 2, 4, 2, 4, 2, 4, 2, 4, 2]}})
        assert answered.status_code == 201, answered.text

    page = open_console(browser, server)
    page.goto(f"{server.base_url}/console/#/study/{study_id}/results")
    expect(page.locator(".rs-downloads")).to_be_visible()
    found: dict[str, list[dict[str, str]]] = {}
    for button, format in (("#rs-items", "items"), ("#rs-audit", "audit"),
                           ("#rs-codebook", "codebook")):
        with page.expect_download() as info:
            page.click(button)
        download = info.value
        assert download.suggested_filename == f"Export_study-{format}.csv"
        text = Path(download.path()).read_text(encoding="utf-8")
        found[format] = list(csv.DictReader(io.StringIO(text, newline="")))
    [sus] = found["items"]
    assert (sus["participant"], sus["instrument"], sus["sus_1"], sus["sus_score"]) == (
        "P01", "sus", "4", "75.0")
    assert all(row["study"] == STUDY for row in found["audit"])
    assert {"long", "wide", "items", "audit", "codebook"} == {
        row["file"] for row in found["codebook"]}
    page.close()
