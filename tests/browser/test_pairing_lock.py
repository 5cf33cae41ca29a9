"""The console under the security headers: the Live, Devices and watch pages work in
Chromium with the Content Security Policy (no violation reported), and the Devices page
shows that pairing is locked after too many wrong codes from several addresses."""

from __future__ import annotations

import httpx
from playwright.sync_api import expect

from tests.support.pages import open_console
from tests.support.server import FIRST_PAIRING_CODE


def csp_violations(page) -> list[str]:  # noqa: ANN001
    """Collects the page's CSP violation reports as they happen."""
    seen: list[str] = []
    page.on("console", lambda message: seen.append(message.text)
            if "Content Security Policy" in message.text else None)
    page.on("pageerror", lambda error: seen.append(str(error)))
    return seen


def test_the_devices_page_shows_pairing_locked_and_pages_keep_to_the_policy(browser, server):
    page = open_console(browser, server)
    violations = csp_violations(page)
    page.reload()
    page.wait_for_selector("#live[data-state='live']")
    expect(page.locator("#pairing-code")).to_have_text(FIRST_PAIRING_CODE)
    page.goto(f"{server.base_url}/console/#/devices")
    expect(page.locator("#devices-page")).to_contain_text(FIRST_PAIRING_CODE)
    wrong = f"{(int(FIRST_PAIRING_CODE) + 1) % 10**6:06d}"
    for i in range(20):  # five from each of four addresses
        with httpx.Client(base_url=server.base_url, timeout=30.0, transport=httpx.HTTPTransport(
                local_address=f"127.0.0.{2 + i % 4}")) as client:
            assert client.post("/api/pair", json={"code": wrong}).status_code == 401
    page.reload()
    locked = page.locator("#devices-page [data-role='pairing-locked']")
    expect(locked).to_contain_text("pairing locked for")
    expect(locked).to_contain_text("s after too many wrong codes")
    watch = browser.new_page(viewport={"width": 360, "height": 360})
    watch_violations = csp_violations(watch)
    watch.goto(f"{server.base_url}/watch/")
    watch.fill("#code", FIRST_PAIRING_CODE)
    watch.click("#pair")
    expect(watch.locator("body")).to_contain_text("pairing: locked for")
    assert violations == [] and watch_violations == [], (violations, watch_violations)
    watch.close()
    page.close()
