"""The Training page on a rig where no recording runs: it asks the rig whether one does
(GET /api/rigs/{rig}/recording) and is told plainly that none does, {"running": false},
not a 404 that the browser reports as a failed request; it offers Start and shows no
error. (Following a running recording is tests/browser/test_training.py's.)"""

from __future__ import annotations

from playwright.sync_api import expect

from tests.support.pages import open_console


def test_the_training_page_opens_on_an_idle_rig_without_a_failed_request(browser, server):
    page = open_console(browser, server)
    failed: list[str] = []
    page.on("response", lambda r: failed.append(f"{r.status} {r.url}")
            if r.status >= 400 else None)
    page.on("console", lambda m: failed.append(m.text) if m.type == "error" else None)
    with page.expect_response(lambda r: r.url.endswith("/api/rigs/sim/recording")) as asked:
        page.goto(f"{server.base_url}/console/#/training")
    answer = asked.value
    assert answer.status == 200
    assert answer.json() == {"running": False}
    expect(page.locator("#tr-start")).to_be_visible()
    expect(page.locator("#tr-stop")).to_be_hidden()
    expect(page.locator("[data-role='start-error']")).to_be_hidden()
    assert failed == []
    page.close()
