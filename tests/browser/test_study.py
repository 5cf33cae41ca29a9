"""The console's Study pages in real Chromium at tablet size (1024x768): create a study,
add a participant with consent, run the first trial from the run sheet (REC badge,
running timer, two touched pins, a reload mid-trial restores the same trial's timer),
stop it and see the saved result, answer the SUS (a missing item is named first),
import a long CSV through the file picker (a bad file names its row and column), then
open Results (table with its Mean row, SVG plots) and download the long CSV."""

from __future__ import annotations

import csv
import io
import re
import time
from pathlib import Path

from playwright.sync_api import expect

from tests.support.held_input import held_input
from tests.support.pages import WAIT_S, open_console

STUDY = "Pilot study"
# Three more participants with both interfaces on the slalom: with P01's smartwatch
# trial the slalom has 3 paired participants.
GOOD_CSV = (
    "participant,interface,course,travel_time_s,pins\n"
    "P02,smartwatch,slalom,31.5,1\n"
    "P02,remote,slalom,42.0,0\n"
    "P03,remote,slalom,39.0,2\n"
    "P03,smartwatch,slalom,35.25,0\n"
    "P04,smartwatch,slalom,28.0,0\n"
    "P04,remote,slalom,30.5,1\n"
)
BAD_CSV = GOOD_CSV.replace("P03,remote,slalom,39.0,2", "P03,remote,slalom,39.0,two")


def elapsed_ms(page) -> int:
    return int(page.locator("#sr-timer").get_attribute("data-elapsed-ms"))


def test_study_run_sheet_questionnaire_and_results(browser, server):
    page = open_console(browser, server)

    # Studies page: create a study with the defaults.
    page.click("#nav a[data-page='study']")
    expect(page.locator("#st-new-interfaces")).to_have_value("smartwatch, remote")
    expect(page.locator("#st-new-courses")).to_have_value("slalom, targets, building")
    expect(page.locator("#st-new-penalty")).to_have_value("5")
    page.fill("#st-new-name", STUDY)
    # Start to Stop: this trial is stopped without the robot leaving the start zone.
    page.select_option("#st-new-timing", "manual")
    page.click("#st-create")

    # The study: add P01 with consent (the name is kept apart).
    expect(page.locator(".sx-title h1")).to_have_text(STUDY)
    expect(page.locator(".sx-identity legend")).to_contain_text("kept apart, not exported")
    page.fill("#sp-age", "25-34")
    page.select_option("#sp-hand", "right")
    page.check("#sp-consent")
    page.fill("#sp-name", "Ada Example")
    page.click("#sp-submit")
    row = page.locator("#sp-participants tr[data-participant='P01']")
    expect(row).to_contain_text("✓ given")
    expect(row).to_contain_text("0 / 6 done")
    row.locator(".sp-runsheet").click()

    # Run sheet: the first planned trial is next; start it.
    next_row = page.locator("#sr-trials tr.sr-next")
    expect(next_row).to_contain_text("Smartwatch")
    expect(next_row).to_contain_text("Slalom")
    with held_input(server, "smartwatch"):  # a smartwatch trial starts with its watch on
        page.click("#sr-start")
        expect(page.locator("#sr-rec")).to_have_text("REC")
    runner = page.locator("#sr-runner")
    expect(page.locator("#sr-rec")).to_have_text("REC")
    expect(runner).to_have_class(re.compile(r"\brecording\b"))
    trial_id = runner.get_attribute("data-trial-id")
    assert trial_id
    page.wait_for_function(
        "() => Number(document.querySelector('#sr-timer')?.dataset.elapsedMs) >= 1000")
    expect(page.locator("#sr-timer")).not_to_have_text("0:00.0")

    page.click("#sr-pin-plus")
    page.click("#sr-pin-plus")
    expect(page.locator("#sr-pins")).to_have_text("2")
    expect(page.locator("#sr-pin-state")).to_have_attribute("data-state", "saved")

    # A reload mid-trial restores the running timer of the same trial, not a new one.
    before = elapsed_ms(page)
    page.reload()
    expect(page.locator("#sr-rec")).to_have_text("REC")
    expect(page.locator("#sr-runner")).to_have_attribute("data-trial-id", trial_id)
    page.wait_for_function("() => document.querySelector('#sr-timer')?.dataset.elapsedMs")
    after = elapsed_ms(page)
    assert after >= before
    page.wait_for_function(  # and it keeps running
        f"() => Number(document.querySelector('#sr-timer').dataset.elapsedMs) > {after}")
    expect(page.locator("#sr-pins")).to_have_text("2")

    # Stop: the saved result at once.
    page.click("#sr-stop")
    result = page.locator("#sr-result")
    expect(result).to_contain_text("Saved: trial 1")
    expect(result.locator("[data-role='pins']")).to_have_text("2")
    expect(result.locator("[data-role='penalty']")).to_have_text("10.0 s")
    expect(result.locator("[data-role='total']")).to_have_text(re.compile(r"^\d+\.\d\d s$"))
    travel = float(result.locator("[data-role='travel']").text_content().split()[0])
    total = float(result.locator("[data-role='total']").text_content().split()[0])
    assert travel * 1000 >= after and abs(total - travel - 10.0) < 0.011
    expect(page.locator(f"#sr-trials tr[data-trial-id='{trial_id}']")).to_have_attribute(
        "data-state", "completed")
    expect(page.locator("#sr-rec")).to_have_count(0)

    # SUS for the smartwatch: a missing item is named before anything is sent.
    page.click(".sr-q[data-instrument='sus'][data-interface='smartwatch']")
    for item, answer in enumerate([4, 2, 5, 1, 4, 2, 4, 1, 5], start=1):
        page.check(f"#sus-{item}-{answer}")
    page.click("#sq-submit")
    expect(page.locator("#sq-error")).to_have_text("Item 10 is not answered.")
    expect(page.locator(".sq-item[data-item='10']")).to_have_class(re.compile(r"\bsq-missing\b"))
    page.check("#sus-10-2")
    page.click("#sq-submit")
    sus = page.locator(".sr-q[data-instrument='sus'][data-interface='smartwatch']")
    expect(sus).to_contain_text("answered")

    # Import a long CSV through the Studies page: a bad file first, then the good one.
    page.click(".sx-crumbs a:text('Studies')")
    page.fill("#st-import-study", STUDY)
    page.set_input_files("#st-import-file", files=[{
        "name": "bad.csv", "mimeType": "text/csv", "buffer": BAD_CSV.encode()}])
    error = page.locator("#st-import-file").locator("xpath=ancestor::section").locator(".sx-error")
    expect(error).to_contain_text("Row 3 (spreadsheet row 4), column pins")
    page.set_input_files("#st-import-file", files=[{
        "name": "pilot-long.csv", "mimeType": "text/csv", "buffer": GOOD_CSV.encode()}])
    expect(page.locator(".sx-import-result")).to_contain_text("6 trials added")
    expect(page.locator(".sx-import-result")).to_contain_text("3 participants created")

    # Results: the slalom table with its Mean row, the statistics and the plots.
    page.click(f".sx-study-list tr:has-text('{STUDY}') a:text('Results')")
    slalom = page.locator(".rs-course[data-course='slalom']")
    expect(slalom.locator("tbody tr")).to_have_count(4)
    expect(slalom.locator("tfoot tr.rs-mean th")).to_have_text("Mean")
    expect(slalom).to_contain_text("3 paired participants")
    expect(slalom.locator("[data-stat='paired_t'] dd")).to_contain_text("t(2) =")
    expect(slalom.locator("svg.plot-paired .plot-pair")).to_have_count(3)
    expect(slalom.locator("svg.plot-box")).to_have_count(1)
    expect(page.locator(".rs-q[data-instrument='sus'] svg.plot-box")).to_have_count(1)

    # The long CSV download has the header and the trial just run, and no names.
    with page.expect_download() as info:
        page.click("#rs-long")
    download = info.value
    assert download.suggested_filename == "Pilot_study-long.csv"
    text = Path(download.path()).read_text(encoding="utf-8")
    assert text.startswith("study,participant,trial,interface,course,state,attempt")
    rows = list(csv.DictReader(io.StringIO(text)))
    first = next(r for r in rows if r["participant"] == "P01" and r["trial"] == "1")
    assert (first["interface"], first["course"], first["state"]) == (
        "smartwatch", "slalom", "completed")
    assert first["pins"] == "2" and first["penalty_s"] == "10.0"
    assert sum(r["participant"] in ("P02", "P03", "P04") for r in rows) == 6
    assert "Ada Example" not in text
    page.close()


def test_paired_plot_labels_do_not_overlap_when_totals_are_close(browser, server):
    """Participants with nearly the same total: their labels are moved apart, each still
    beside its own point's height (at most a few labels' height away)."""
    page = open_console(browser, server)
    positions = page.evaluate("""async () => {
      const { pairedPlot } = await import('./plots.js');
      const pairs = [['P01', 30, 45.0], ['P02', 31, 45.1], ['P03', 29, 45.3], ['P04', 33, 45.4],
                     ['P05', 28, 60.0]].map(([label, a, b]) => ({ label, a, b }));
      const svg = pairedPlot({ labels: ['Smartwatch', 'Remote'], pairs, unit: 's' });
      document.body.append(svg);
      return [...svg.querySelectorAll('.plot-pair')].map((g) => ({
        label: g.dataset.participant,
        text: Number(g.querySelector('text').getAttribute('y')),
        point: Number(g.querySelectorAll('circle')[1].getAttribute('cy')) }));
    }""")
    assert [p["label"] for p in positions] == ["P01", "P02", "P03", "P04", "P05"]
    ys = sorted(p["text"] for p in positions)
    assert min(b - a for a, b in zip(ys, ys[1:], strict=False)) >= 10.5, positions
    for p in positions:
        assert abs(p["text"] - p["point"]) < 4 * 11, p
    page.close()


def test_trial_notes_are_saved_while_typing_and_survive_a_reload(browser, server):
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={"name": "Notes"}).json()
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
    page = open_console(browser, server)
    page.goto(f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}")
    with held_input(server, "smartwatch"):  # a smartwatch trial starts with its watch on
        page.click("#sr-start")
        expect(page.locator("#sr-rec")).to_have_text("REC")
    trial_id = page.locator("#sr-runner").get_attribute("data-trial-id")
    page.locator("#sr-notes").press_sequentially("pin 3 wobbled")  # focus stays in it

    def stored() -> str:
        with server.client(admin=True) as api:
            return api.get(f"/api/study/trials/{trial_id}").json()["notes"]

    deadline = time.monotonic() + WAIT_S
    while stored() != "pin 3 wobbled" and time.monotonic() < deadline:
        time.sleep(0.2)
    assert stored() == "pin 3 wobbled"  # saved with the field still focused
    page.reload()
    expect(page.locator("#sr-notes")).to_have_value("pin 3 wobbled")
    page.close()
