"""The console when its server stops answering, in real Chromium against a real server
process killed with SIGKILL (as in a crash or a pulled plug) and started again on the
same port and data:

- the run sheet of a running trial shows a banner that the server is unreachable at
  once, its trial timer stops counting and its REC badge goes off; when the server is
  back the banner goes, and the sheet shows the trial as the server now has it (the
  restarted server marked it interrupted);
- the Remote page names the dead server "server unreachable", not "another console
  drives this rig" (the last state it had, which this console's own remote filled).

No timed assertions: expect() waits on each condition; "the timer stopped" is its
reading unchanged while the page's own clock runs on."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import expect

from tests.browser.test_remote import open_remote, take_control
from tests.support.pages import WAIT_MS, open_console
from tests.support.server import ServerProcess

# Interfaces for which Start needs neither a watch nor the remote.
NO_DEVICE_STUDY = {"interfaces": ["keyboard", "mouse"], "courses": ["slalom"],
                   "timing": "manual"}


@pytest.fixture
def process(tmp_path):
    """A server process of its own, to kill; `restart` brings it back on its port."""
    servers = [ServerProcess(tmp_path / "data").start()]
    yield servers
    for server in servers:
        server.stop()


def restart(servers: list[ServerProcess]) -> ServerProcess:
    dead = servers[-1]
    again = ServerProcess(dead.data_dir, port=dead.port).start()
    servers.append(again)
    return again


def elapsed_ms(page) -> int:
    return int(page.get_attribute("#sr-timer", "data-elapsed-ms") or 0)


def page_clock_passes(page, ms: int) -> None:
    """Waits until the page's own clock has run on by ms."""
    t0 = page.evaluate("performance.now()")
    page.wait_for_function(f"() => performance.now() > {t0 + ms}", polling=100,
                           timeout=WAIT_MS)


def test_the_run_sheet_shows_a_dead_server_at_once_and_recovers(browser, process):
    server = process[0]
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={"name": "Crash sheet",
                                                     **NO_DEVICE_STUDY}).json()
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
    page = open_console(browser, server)
    page.goto(f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}")
    page.click("#sr-start")
    rec = page.locator("#sr-rec")
    expect(rec).to_have_text("REC")
    expect(page.locator("#sr-offline")).to_be_hidden()
    page.wait_for_function(
        "() => Number(document.querySelector('#sr-timer').dataset.elapsedMs) > 500",
        polling=100, timeout=WAIT_MS)

    server.kill()
    banner = page.locator("#sr-offline")
    expect(banner).to_be_visible()
    expect(banner).to_contain_text("Server unreachable")
    expect(banner).to_contain_text("timer is stopped")
    expect(rec).to_have_attribute("data-state", "off")
    expect(rec).to_have_text("REC off")
    expect(page.locator("#sr-runner")).not_to_have_class(re.compile(r"\brecording\b"))
    expect(page.locator("#live")).to_have_attribute("data-state", "offline")
    shown = elapsed_ms(page)
    frozen = page.text_content("#sr-timer")
    page_clock_passes(page, 1500)  # fifteen ticks of the sheet's timer
    assert elapsed_ms(page) == shown
    assert page.text_content("#sr-timer") == frozen

    restart(process)
    expect(banner).to_be_hidden(timeout=WAIT_MS)
    expect(page.locator("#live")).to_have_attribute("data-state", "live")
    # The restarted server found the trial running when it died: interrupted.
    expect(page.locator("#sr-result")).to_contain_text("interrupted")
    expect(page.locator("#sr-trials tr.sr-row").first).to_have_attribute(
        "data-state", "interrupted")
    expect(page.locator("#sr-start")).to_be_enabled()  # the redo can be planned and run
    page.close()


def test_the_remote_page_names_an_unreachable_server(browser, process):
    server = process[0]
    context, remote = open_remote(browser, server)
    try:
        take_control(remote)
        state = remote.locator("#rm-control-state")
        expect(state).to_have_text("In control: hold to drive.")

        server.kill()
        expect(state).to_contain_text("Server unreachable")
        expect(state).not_to_contain_text("Another console")
        expect(remote.locator(".remote")).to_have_attribute("data-claimed", "false")
        expect(remote.locator(".remote")).to_have_attribute("data-server", "unreachable")
        expect(remote.locator("#rm-claim")).to_be_disabled()

        restart(process)
        expect(remote.locator(".remote")).to_have_attribute("data-server", "live",
                                                            timeout=WAIT_MS)
        expect(state).to_have_text("Not in control.")
        expect(remote.locator("#rm-claim")).to_be_enabled()
        take_control(remote)  # the restarted server gives it back
    finally:
        context.close()
