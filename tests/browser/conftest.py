"""Real Chromium (Debian's package) driven by Playwright, against a real server.

The server is the app served from this process on a real port (InProcessServer, over a
copy of the session's migrated database): nothing here needs a process of its own.

Never skipped: without Chromium the suite fails and says how to install it
(`make test` installs it when it runs as root).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from playwright.sync_api import expect, sync_playwright

from tests.support.pages import WAIT_MS
from tests.support.server import InProcessServer

CHROMIUM = Path(os.environ.get("WRISTPILOT_CHROMIUM", "/usr/bin/chromium"))
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--no-first-run", "--disable-sync",
        "--disable-dev-shm-usage"]
# How long an expect() waits for its condition (Playwright's default is 5 s): generous,
# for a loaded machine; it returns as soon as the condition holds.
expect.set_options(timeout=WAIT_MS)


# Module scope, not session: Playwright's sync API keeps an asyncio loop running in this
# thread while it is open, and the integration tests call asyncio.run.
@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.fail(f"Chromium is missing at {CHROMIUM}: sudo apt-get update && "
                    "sudo apt-get install -y chromium (or run `make test` as root)")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield browser
        browser.close()


@pytest.fixture
def server(tmp_path, migrated_sqlite):
    running = InProcessServer(tmp_path / "data", template=migrated_sqlite).start()
    yield running
    running.stop()
