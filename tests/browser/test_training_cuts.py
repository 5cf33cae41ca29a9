"""The Training page in real Chromium shows the motion segmenter's cuts on a recording:
bands over the plot where the segments are, the count of segments found against epochs
labelled, and why an epoch went unfound; after a segmented set is built from the
recording, its report says the same with the set's own thresholds."""

from __future__ import annotations

from playwright.sync_api import expect

from tests.support.pages import WAIT_MS, open_console
from tests.support.recordings import store_synthetic_recording


def test_the_segmenters_cuts_are_drawn_over_the_recording(browser, server):
    recording = store_synthetic_recording(server.database)
    console = open_console(browser, server)
    console.click("#nav a[data-page='training']")
    console.click(f"#tr-recordings [data-id='{recording.id}']")

    bands = console.locator("#tr-cuts .tr-cut")
    expect(bands).to_have_count(15)
    expect(console.locator("[data-role='cuts-count']")).to_have_text(
        "15 segments found / 16 epochs labelled")
    expect(bands.first).to_be_visible()
    # Each band sits over its epoch: the first over the first gesture, in plot pixels.
    plot = console.locator("#tr-plot")
    left, right, t0, t1 = (float(plot.get_attribute(f"data-{k}"))
                           for k in ("left", "right", "t0", "t1"))
    _, start, end = recording.performed[0]
    box, frame = bands.first.bounding_box(), plot.bounding_box()
    x_start = frame["x"] + left + (start * 1000 - t0) / (t1 - t0) * (right - left)
    x_end = frame["x"] + left + (end * 1000 - t0) / (t1 - t0) * (right - left)
    assert abs(box["x"] - x_start) < 4 and abs(box["x"] + box["width"] - x_end) < 4, box
    assert bands.first.get_attribute("data-epoch") == "0"
    assert "epoch 1 (up)" in bands.first.get_attribute("title")

    # The labelled span with no gesture in it says why it went unfound.
    unfound = console.locator(".tr-epoch").nth(15)
    expect(unfound.locator(".tr-cut-why")).to_have_attribute("data-why", "none")
    expect(unfound).to_contain_text("segmenter: no segment")
    expect(console.locator("[data-role='cuts']")).to_contain_text("unfound: 16. up")

    # Rejected and saved, it is no longer labelled; the rest built into a segmented set,
    # whose report shows the cuts with the set's thresholds.
    unfound.locator(".tr-reject").click()
    for i in range(15):
        console.locator(".tr-epoch").nth(i).locator(".tr-accept").click()
    console.click("#tr-save")
    expect(console.locator("[data-role='cuts-count']")).to_have_text(
        "15 segments found / 15 epochs labelled")
    expect(console.locator(".tr-cut-why")).to_have_count(0)
    console.select_option("#tr-method", "segmented")
    console.click("#tr-build")
    summary = console.locator("#tr-report [data-role='report-cuts']")
    expect(summary).to_be_visible(timeout=120_000)
    expect(summary).to_contain_text(f"Segmenter cuts on recording #{recording.id} "
                                     "(template set ")
    expect(summary).to_contain_text("15 segments found / 15 epochs labelled")
    expect(console.locator("[data-role='cuts']")).to_contain_text("template set")
    expect(bands).to_have_count(15)
    console.close()


def test_a_recording_with_no_labelled_epoch_says_why_it_has_no_cuts(browser, server):
    recording = store_synthetic_recording(server.database)
    with server.client(admin=True) as c:
        epochs = c.get(f"/api/recordings/{recording.id}", params={"samples": False}
                       ).json()["epochs"]
        c.put(f"/api/recordings/{recording.id}/epochs", json={"epochs": [
            {"id": e["id"], "status": "rejected"} for e in epochs]}).raise_for_status()
    console = open_console(browser, server)
    console.click("#nav a[data-page='training']")
    console.click(f"#tr-recordings [data-id='{recording.id}']")
    expect(console.locator("[data-role='cuts']")).to_contain_text(
        "Segmenter: recording", timeout=WAIT_MS)
    expect(console.locator("[data-role='cuts']")).to_contain_text("no labelled epoch")
    expect(console.locator("#tr-cuts .tr-cut")).to_have_count(0)
    console.close()
