"""The run sheet's rows carry their trials' numbers, the ones the runner, the notices,
the history and the exports use: after a reorder the rows keep them, so "trial 2" on the
runner is the row that says 2, not the second row."""

from __future__ import annotations

from playwright.sync_api import expect

from tests.support.pages import open_console


def test_rows_show_the_trial_numbers_the_runner_uses_after_a_reorder(browser, server):
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={
            "name": "Numbers", "interfaces": ["smartwatch", "remote"],
            "courses": ["slalom", "targets"], "timing": "manual"}).json()
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
        path = f"/api/study/participants/{participant['id']}"
        planned = api.get(f"{path}/run-sheet").json()["trials"]
        # The first block's two trials swapped (the block holds).
        order = [planned[1]["id"], planned[0]["id"]] + [t["id"] for t in planned[2:]]
        reordered = api.post(f"{path}/order", json={
            "trial_ids": order, "reason": "the targets course was being set up"})
        assert reordered.status_code == 200, reordered.text
        trials = api.get(f"{path}/run-sheet").json()["trials"]
    assert [t["id"] for t in trials] == order
    numbers = [str(t["number"]) for t in trials]
    assert numbers[:2] == [str(planned[1]["number"]), str(planned[0]["number"])]

    page = open_console(browser, server)
    page.goto(f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}")
    cells = page.locator("#sr-trials tr.sr-row .sr-number")
    expect(cells).to_have_text(numbers)
    # The runner's next trial is the first row, named by the number that row shows.
    expect(page.locator("#sr-runner, .sr-runner-main").first).to_contain_text(
        f"trial {numbers[0]}")
    page.close()
