"""The Devices page: a paired watch listed, control taken from it (its socket closed with
4410) and given back, and its token revoked."""

from __future__ import annotations

import asyncio
import threading

from playwright.sync_api import expect

from tests.support.pages import open_console
from tests.support.watch import WatchClient


def watch_in_thread(server, token: str):
    """A watch connected from its own thread (Playwright's sync API holds this thread's
    event loop); .connected is set once welcomed, .result holds the close code."""
    connected = threading.Event()
    result: dict = {}

    async def run() -> None:
        async with WatchClient(server.ws_url, token) as watch:
            connected.set()
            await asyncio.wait_for(watch.ws.wait_closed(), 30)
            result["code"] = watch.ws.close_code

    thread = threading.Thread(target=lambda: asyncio.run(run()), daemon=True)
    thread.start()
    assert connected.wait(10)
    return thread, result


def test_take_control_give_back_and_revoke_from_the_devices_page(browser, server):
    token = server.pair()
    page = open_console(browser, server)
    thread, result = watch_in_thread(server, token)
    page.goto(f"{server.base_url}/console/#/devices")
    expect(page.locator("#devices-table tr[data-device='1']")).to_contain_text("connected")
    page.click("button[data-rig='sim'][data-action='take']")
    thread.join(10)
    assert result.get("code") == 4410
    expect(page.locator("#notices")).to_contain_text("You control rig sim")
    page.click("button[data-rig='sim'][data-action='give']")
    expect(page.locator("#notices")).to_contain_text("may connect again")
    page.on("dialog", lambda dialog: dialog.accept())
    page.click("#devices-table button[data-device='1']")
    expect(page.locator("#devices-table tr[data-device='1']")).to_contain_text("revoked")
    with server.client(admin=True) as c:
        assert c.get("/api/devices").json()["devices"][0]["revoked"] is True
    page.close()


def say_hello(server, token: str) -> None:
    """A watch's hello and goodbye, from a thread of its own (as watch_in_thread): the
    server keeps what the watch said it is and where it connected from."""
    async def hello() -> None:
        async with WatchClient(server.ws_url, token):
            pass

    thread = threading.Thread(target=lambda: asyncio.run(hello()), daemon=True)
    thread.start()
    thread.join(30)
    assert not thread.is_alive()


def test_the_devices_page_names_each_watch_and_where_it_last_connected_from(browser, server):
    first = server.pair()
    server.pair()  # a second watch that has not connected yet
    say_hello(server, first)
    page = open_console(browser, server)
    page.goto(f"{server.base_url}/console/#/devices")
    named = page.locator("#devices-table tr[data-device='1']")
    expect(named.locator("[data-role='device-name']")).to_have_text(
        "pytest watch")
    expect(named.locator("[data-role='address']")).to_have_text("from 127.0.0.1")
    silent = page.locator("#devices-table tr[data-device='2']")
    expect(silent.locator("[data-role='device']")).to_contain_text("not connected yet")
    expect(silent.locator("[data-role='address']")).to_have_count(0)
    page.close()
