"""The console and the watch page opened in Chromium, signed in and paired."""

from __future__ import annotations

import subprocess
import sys

from tests.support.server import ADMIN_TOKEN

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
    page.wait_for_selector("#live[data-state='live']", timeout=10000)
    return page


def add_account(server) -> tuple[str, str]:
    """(username, password) of an experimenter account made with `wristpilot user add`."""
    username, password = ACCOUNT
    created = subprocess.run([sys.executable, "-m", "server.cli", "user", "add", username,
                              "--password-stdin", "--data-dir", str(server.data_dir)],
                             input=password + "\n", capture_output=True, text=True,
                             timeout=60)
    assert created.returncode == 0, created.stderr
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
    page.wait_for_selector("#live[data-state='live']", timeout=10000)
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
    watch.wait_for_selector("#start", state="visible", timeout=10000)
    watch.click("#start")
    watch.wait_for_selector("#conn[data-state='connected']", timeout=10000)
    return context, watch
