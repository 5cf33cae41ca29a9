"""Corrections and the participant's history in real Chromium, signed in as an
experimenter: the Correct dialog of a completed trial refuses a correction without a
reason and saves nothing, then saves one with a reason (the row shows the original);
Redo asks why; the History card lists the participant's audit entries newest first, each
with its time, account, action and what changed."""

from __future__ import annotations

import re

from playwright.sync_api import expect

from tests.support.pages import ACCOUNT, open_console_with_account


def test_correct_dialog_redo_reason_and_history(browser, server):
    page = open_console_with_account(browser, server)
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={
            "name": "History", "interfaces": ["keyboard", "joystick"],
            "courses": ["slalom", "targets"], "timing": "manual"}).json()
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
        trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                        ).json()["trials"][0]
        assert api.post(f"/api/study/trials/{trial['id']}/start",
                        json={"rig": "sim"}).status_code == 200
        done = api.post(f"/api/study/trials/{trial['id']}/stop", json={"pins": 1}).json()
    page.goto(f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}")
    history = page.locator("#sr-history .sx-history-entry")
    expect(history).to_have_count(3)
    # Newest first: the admin token's Stop, Start, then the participant.
    expect(history.nth(0)).to_contain_text("trial completed")
    expect(history.nth(0)).to_contain_text("admin")
    expect(history.nth(0)).to_contain_text("trial 1")
    expect(history.nth(2)).to_contain_text("participant added")

    row = page.locator(f"#sr-trials tr[data-trial-id='{trial['id']}']")
    row.locator(".sr-correct").click()
    dialog = page.locator("#sr-correct-dialog")
    expect(dialog).to_be_visible()
    expect(page.locator("#sr-correct-pins")).to_have_value("1")
    page.fill("#sr-correct-travel", "42.5")
    page.fill("#sr-correct-pins", "3")
    page.click("#sr-correct-dialog-submit")
    expect(page.locator("#sr-correct-dialog-error")).to_contain_text("Reason")
    with server.client(admin=True) as api:  # refused in the page: nothing was sent
        assert api.get(f"/api/study/trials/{trial['id']}").json()["pins"] == 1
    page.fill("#sr-correct-reason", "video shows two more pins")
    page.click("#sr-correct-dialog-submit")
    expect(dialog).to_have_count(0)
    expect(row).to_contain_text("57.50 s")  # 42.5 s + 3 pins x 5 s
    expect(row).to_contain_text(f"was {done['travel_time_s']:.2f} s, 1 pin)")
    expect(row).to_contain_text("video shows two more pins")

    expect(history).to_have_count(4)
    newest = history.nth(0)
    expect(newest).to_have_attribute("data-action", "correct")
    expect(newest).to_contain_text("result corrected")
    expect(newest).to_contain_text(ACCOUNT[0])  # the signed-in experimenter
    expect(newest).to_contain_text(re.compile(r"pins 1 → 3"))
    expect(newest).to_contain_text(f"travel {done['travel_time_s']:.2f} s → 42.50 s")
    expect(newest).to_contain_text("reason: video shows two more pins")
    expect(newest.locator("time")).to_have_attribute("datetime", re.compile(r"^\d{4}-"))

    # Redo asks why, and keeps it with the new attempt.
    row.locator(".sr-redo").click()
    page.click("#sr-redo-dialog-submit")
    expect(page.locator("#sr-redo-dialog-error")).to_contain_text("Reason")
    page.fill("#sr-redo-reason", "participant misread the course")
    page.click("#sr-redo-dialog-submit")
    expect(page.locator("#sr-redo-dialog")).to_have_count(0)
    expect(page.locator("#sr-trials tr.sr-row")).to_have_count(5)
    expect(page.locator("#sr-trials")).to_contain_text("redo: participant misread the course")
    expect(history).to_have_count(5)
    expect(history.nth(0)).to_have_attribute("data-action", "redo")
    expect(history.nth(0)).to_contain_text("reason: participant misread the course")

    with server.client(admin=True) as api:
        entries = api.get(f"/api/study/studies/{study['id']}/audit").json()["entries"]
    assert [(e["action"], e["account"]) for e in entries] == [
        ("create_study", "admin"), ("add_participant", "admin"), ("start", "admin"),
        ("finish", "admin"), ("correct", ACCOUNT[0]), ("redo", ACCOUNT[0])]
    page.close()
