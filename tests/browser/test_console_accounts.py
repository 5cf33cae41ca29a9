"""Signing in to the console with an experimenter account: the session survives a
reload, sign-out ends it, and a wrong password is refused with a plain message."""

from __future__ import annotations

from playwright.sync_api import expect

from tests.support.pages import add_account


def test_account_sign_in_survives_a_reload_and_sign_out_ends_it(browser, server):
    username, password = add_account(server)
    page = browser.new_page(viewport={"width": 1024, "height": 768})
    page.goto(f"{server.base_url}/console/")
    page.fill("#username", username)
    page.fill("#password", "not the password")
    page.click("#sign-in")
    expect(page.locator("#signin-error")).to_contain_text("wrong username or password")

    page.fill("#password", password)
    page.click("#sign-in")
    expect(page.locator("#live")).to_have_attribute("data-state", "live")
    expect(page.locator("#sign-out")).to_contain_text(username)
    # The cookie is HttpOnly: page scripts cannot read it.
    assert "wristpilot_session" not in page.evaluate("document.cookie")
    # A state change from the page carries the CSRF token: switching the e-stop works.
    page.click("#estop")
    expect(page.locator("#estop-banner")).to_be_visible()

    page.reload()
    expect(page.locator("#live")).to_have_attribute("data-state", "live")
    page.click("#sign-out")
    expect(page.locator("#signin-view")).to_be_visible()
    page.reload()
    expect(page.locator("#signin-view")).to_be_visible()
    expect(page.locator("#app-view")).to_be_hidden()
    page.close()
