"""The console and the watch page opened in Chromium, signed in and paired."""

from __future__ import annotations

from tests.support.server import ADMIN_TOKEN

# How long a test waits for a condition (on the page, or in the rig's state) before it
# fails: long, because a loaded machine can be slow, and a wait ends as soon as its
# condition holds, so a passing test pays nothing for it. How promptly the server acts
# (the dead man's 0.5 s) is the unit tests' business, on a clock of their own.
WAIT_MS = 30_000
WAIT_S = WAIT_MS / 1000

ACCOUNT = ("erin", "a long enough password")

RECORD_VIBRATE = """
window.__vibrations = [];
navigator.vibrate = function (pattern) { window.__vibrations.push(pattern); return true; };
"""


def open_console(browser, server):
    """The console at tablet size, signed in, its live socket up."""
    page = browser.new_page(viewport={"width": 1024, "height": 768})
    page.goto(f"{server.base_url}/console/")
    page.click("#token-fields summary")
    page.fill("#admin-token", ADMIN_TOKEN)
    page.click("#sign-in")
    page.wait_for_selector("#live[data-state='live']", timeout=WAIT_MS)
    return page


def add_account(server) -> tuple[str, str]:
    """(username, password) of an experimenter account, added to the server's database
    as `wristpilot user add` adds it (the command itself is tested in
    tests/integration/test_accounts.py; a subprocess here cost seconds of imports)."""
    from server.db.accounts import AccountStore
    from server.db.engine import default_url, make_engine, session_factory

    username, password = ACCOUNT
    engine = make_engine(default_url(server.data_dir))
    try:
        AccountStore(session_factory(engine)).add_user(username, password)
    finally:
        engine.dispose()
    return username, password


def open_console_with_account(browser, server):
    """The console at tablet size, signed in with an experimenter account (a session
    cookie and CSRF header, no token), its live socket up."""
    username, password = add_account(server)
    page = browser.new_page(viewport={"width": 1024, "height": 768})
    page.goto(f"{server.base_url}/console/")
    page.fill("#username", username)
    page.fill("#password", password)
    page.click("#sign-in")
    page.wait_for_selector("#live[data-state='live']", timeout=WAIT_MS)
    return page


def open_paired_watch(browser, server, code: str):
    """(context, page): the watch page at 360x360, paired with `code` and started, with
    navigator.vibrate recording its calls in window.__vibrations."""
    context = browser.new_context(viewport={"width": 360, "height": 360})
    context.add_init_script(RECORD_VIBRATE)
    watch = context.new_page()
    watch.goto(f"{server.base_url}/watch/")
    watch.fill("#code", code)
    watch.click("#pair")
    watch.wait_for_selector("#start", state="visible", timeout=WAIT_MS)
    watch.click("#start")
    watch.wait_for_selector("#conn[data-state='connected']", timeout=WAIT_MS)
    return context, watch
