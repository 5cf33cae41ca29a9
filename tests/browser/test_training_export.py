"""The Training page's files in real Chromium: import a recordings CSV (it appears as a
recording and opens), export it again (the downloaded file has the documented header),
build a template set with the verified method (the report shows both methods, the
original as the baseline), and download a confusion matrix as SVG; signed in with the
admin token and with an experimenter account (a session cookie, no token)."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition.synthetic import synth_gesture
from tests.support.pages import WAIT_MS, open_console, open_console_with_account

HEADER = "example,label,t_ms,ax,ay,az,gx,gy,gz"


def performances_csv(seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    lines = [HEADER]
    for n in range(12):
        name = ("up", "circle")[n % 2]
        epoch = synth_gesture(name, 50.0, "right", rng, amplitude=rng.uniform(0.85, 1.15),
                              speed=rng.uniform(0.9, 1.1), margin=0.1)
        lines += [",".join([f"p{n}", name, f"{i * 20.0:.1f}", *(f"{v:.5f}" for v in row)])
                  for i, row in enumerate(epoch)]
    return ("\n".join(lines) + "\n").encode()


@pytest.mark.parametrize("sign_in", [open_console, open_console_with_account],
                         ids=["token", "account"])
def test_import_export_build_verified_and_download_the_confusion(browser, server, tmp_path,
                                                                 sign_in):
    console = sign_in(browser, server)
    console.click("#nav a[data-page='training']")
    console.wait_for_selector("#tr-import", state="attached", timeout=WAIT_MS)
    console.fill("#tr-participant", "P05")

    # Import: the file becomes a recording in the list, and opens.
    console.set_input_files("#tr-import", files=[{
        "name": "performances.csv", "mimeType": "text/csv", "buffer": performances_csv(3)}])
    console.wait_for_selector("#tr-epochs .tr-accept", timeout=WAIT_MS)
    recording_id = int(console.get_attribute(".tr-view", "data-recording"))
    row = console.locator(f"#tr-recordings [data-id='{recording_id}']")
    row.wait_for(timeout=WAIT_MS)
    assert "P05" in row.text_content() and "imported" in row.text_content()
    assert console.locator("#tr-epochs .tr-epoch").count() == 12

    # Export: the download is the documented CSV of the accepted epochs.
    with console.expect_download(timeout=WAIT_MS) as download_info:
        console.click("#tr-export")
    download = download_info.value
    assert download.suggested_filename == f"recording-{recording_id}.csv"
    path = tmp_path / "exported.csv"
    download.save_as(path)
    lines = path.read_text().splitlines()
    assert lines[0] == HEADER
    labels = {line.split(",")[1] for line in lines[1:]}
    assert labels == {"up", "circle"}

    # Build with the verified method: both methods in the report, the original first.
    console.select_option("#tr-method", "verified")
    console.click("#tr-build")
    console.wait_for_selector("#tr-report .tr-method-col[data-method='verified']",
                              timeout=60000)
    columns = console.locator("#tr-report .tr-method-col")
    assert [columns.nth(i).get_attribute("data-method") for i in range(columns.count())] == \
        ["paper", "verified"]
    assert "baseline" in columns.nth(0).text_content()
    for i in range(2):
        accuracy = columns.nth(i).locator("[data-role='method-accuracy']").text_content()
        assert accuracy.strip().endswith("%"), accuracy
        assert columns.nth(i).locator(".tr-conf-cell").count() == 4
        assert "found" in columns.nth(i).locator("[data-role='replay']").text_content()
    # The verified method's leave-one-out is its whole decision's, and says so.
    assert "(DTW check + second opinion)" in \
        columns.nth(1).locator(".tr-method-acc").text_content()
    assert "DTW" not in columns.nth(0).locator(".tr-method-acc").text_content()
    assert "verified method" in console.text_content("[data-role='set-state']")
    with server.client(admin=True) as c:
        sets = c.get("/api/template-sets").json()["template_sets"]
    assert [(s["method"], s["participant"]) for s in sets] == [("verified", "P05")]
    # Each method's replay of the recording, per gesture, as the report has it.
    for i, method in enumerate(["paper", "verified"]):
        counts = sets[0]["report"]["methods"][method]["replay"]["per_gesture"]
        assert set(counts) >= {"up", "circle"}
        line = columns.nth(i).locator("[data-role='replay-per-gesture']")
        for gesture, c in counts.items():
            shown = line.locator(f"[data-gesture='{gesture}']")
            assert shown.text_content().startswith(f"{gesture} {c['found']}/{c['epochs']}")
            weak = c["epochs"] > 0 and c["found"] < 0.8 * c["epochs"]
            assert (shown.get_attribute("class") == "tr-warn") == weak

    # The confusion matrix of either method downloads as an SVG file.
    with console.expect_download(timeout=WAIT_MS) as download_info:
        console.click("#tr-report .tr-method-col[data-method='verified'] .tr-svg")
    download = download_info.value
    assert download.suggested_filename == f"template-set-{sets[0]['id']}-verified-confusion.svg"
    svg = tmp_path / "confusion.svg"
    download.save_as(svg)
    text = svg.read_text()
    assert text.lstrip().startswith("<svg") and "verified method" in text
    console.close()
