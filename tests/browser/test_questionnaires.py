"""The questionnaire forms in real Chromium: NASA-TLX's pairs in each participant's own
order (different between two participants, the same after a reload), sliders that start
unset, a half-filled form that survives a reload (and is gone once saved), and the
participant's page, which opens only its one form and nothing else of the console."""

from __future__ import annotations

import re

from playwright.sync_api import expect

from tests.support.pages import open_console

STUDY = {"interfaces": ["gesture", "keypad"], "courses": ["slalom"], "timing": "manual"}


def make_participants(server, count: int = 1) -> tuple[dict, list[dict]]:
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={"name": "Forms", **STUDY})
        assert study.status_code == 201, study.text
        participants = []
        for _ in range(count):
            added = api.post(f"/api/study/studies/{study.json()['id']}/participants",
                             json={"consent": True})
            assert added.status_code == 201, added.text
            participants.append(added.json())
    return study.json(), participants


def form_url(server, study: dict, participant: dict, instrument: str,
             interface: str = "gesture") -> str:
    return (f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}/"
            f"{instrument}/{interface}")


def shown_pairs(page) -> list[tuple[str, str]]:
    expect(page.locator(".sq-pair")).to_have_count(15)
    return [tuple(pair) for pair in page.eval_on_selector_all(
        ".sq-pair", "rows => rows.map(r => [r.dataset.first, r.dataset.second])")]


def test_tlx_order_is_the_participants_own_and_stable_on_reload(browser, server):
    study, (first, second) = make_participants(server, 2)
    page = open_console(browser, server)
    page.goto(form_url(server, study, first, "tlx"))
    order = shown_pairs(page)
    # The buttons show the sides as the order says: left first.
    row = page.locator(".sq-pair").nth(0)
    expect(row.locator(".sq-pick").nth(0)).to_have_attribute("data-pick", order[0][0])
    assert len({frozenset(p) for p in order}) == 15
    page.reload()
    assert shown_pairs(page) == order
    page.goto(form_url(server, study, first, "tlx", "keypad"))
    assert shown_pairs(page) == order  # every form of the participant: one order
    page.goto(form_url(server, study, second, "tlx"))
    other = shown_pairs(page)
    assert other != order and {frozenset(p) for p in other} == {frozenset(p) for p in order}
    page.reload()
    assert shown_pairs(page) == other
    page.close()


def test_a_half_filled_form_survives_a_reload(browser, server):
    study, (participant,) = make_participants(server)
    page = open_console(browser, server)
    page.goto(form_url(server, study, participant, "tlx"))
    pairs = shown_pairs(page)
    # Sliders start unset: no value shown, no answer until moved.
    for key in ("mental", "physical", "temporal", "performance", "effort", "frustration"):
        expect(page.locator(f"#tlx-{key}")).to_have_class(re.compile(r"\bunset\b"))
        expect(page.locator(f"#tlx-{key}-value")).to_have_text("not rated")
    page.locator("#tlx-mental").fill("35")
    page.locator("#tlx-effort").fill("80")
    page.locator(".sq-pair").nth(0).locator(".sq-pick").nth(1).click()
    page.locator(".sq-pair").nth(3).locator(".sq-pick").nth(0).click()

    page.reload()
    expect(page.locator("#sq-draft-note")).to_be_visible()
    expect(page.locator("#tlx-mental-value")).to_have_text("35")
    expect(page.locator("#tlx-effort-value")).to_have_text("80")
    expect(page.locator("#tlx-mental")).not_to_have_class(re.compile(r"\bunset\b"))
    expect(page.locator("#tlx-physical-value")).to_have_text("not rated")
    expect(page.locator("#tlx-physical")).to_have_class(re.compile(r"\bunset\b"))
    assert shown_pairs(page) == pairs
    expect(page.locator(".sq-pair").nth(0).locator(".sq-pick").nth(1)).to_have_attribute(
        "aria-pressed", "true")
    expect(page.locator(".sq-pair").nth(3).locator(".sq-pick").nth(0)).to_have_attribute(
        "aria-pressed", "true")
    expect(page.locator(".sq-pair").nth(1).locator(".sq-pick[aria-pressed='true']")
           ).to_have_count(0)

    # Unset ratings are named; once all is answered the save clears the draft.
    page.click("#sq-submit")
    expect(page.locator("#sq-error")).to_contain_text(
        "Ratings not set: Physical Demand, Temporal Demand, Performance, Frustration")
    for key in ("physical", "temporal", "performance", "frustration"):
        page.locator(f"#tlx-{key}").fill("50")
    rows = page.locator(".sq-pair")
    for index in range(15):
        if rows.nth(index).locator(".sq-pick[aria-pressed='true']").count() == 0:
            rows.nth(index).locator(".sq-pick").nth(0).click()
    page.click("#sq-submit")
    expect(page.locator(".sr-q[data-instrument='tlx'][data-interface='gesture']")
           ).to_contain_text("answered")
    assert page.evaluate("Object.keys(localStorage).filter(k => k.startsWith("
                         "'wristpilot.draft.'))") == []

    # SUS too: two answers kept over a reload.
    page.goto(form_url(server, study, participant, "sus", "keypad"))
    page.check("#sus-1-4")
    page.check("#sus-2-2")
    page.reload()
    expect(page.locator("#sus-1-4")).to_be_checked()
    expect(page.locator("#sus-2-2")).to_be_checked()
    expect(page.locator("#sq-sus input:checked")).to_have_count(2)
    page.close()


def make_link(server, participant: dict, instrument: str) -> dict:
    with server.client(admin=True) as api:
        response = api.post(f"/api/study/participants/{participant['id']}/questionnaires/"
                            "links", json={"interface": "gesture", "instrument": instrument})
        assert response.status_code == 201, response.text
        return response.json()


def test_the_participant_view_opens_only_its_form(browser, server):
    study, (participant,) = make_participants(server)
    link = make_link(server, participant, "sus")
    context = browser.new_context(viewport={"width": 1024, "height": 768})
    tablet = context.new_page()
    requests: list[str] = []
    tablet.on("request", lambda request: requests.append(request.url))
    tablet.goto(f"{server.base_url}{link['path']}")
    expect(tablet.locator("h1")).to_have_text("SUS · Gesture")
    expect(tablet.locator("#sq-sus .sq-item")).to_have_count(10)
    # Only the form: no navigation, no link anywhere, nothing of the console.
    expect(tablet.locator("a")).to_have_count(0)
    expect(tablet.locator("#nav")).to_have_count(0)
    expect(tablet.locator(".sx-crumbs")).to_have_count(0)
    expect(tablet.locator("#sq-skip-box")).to_have_count(0)
    for item in range(1, 6):
        tablet.check(f"#sus-{item}-3")
    tablet.reload()  # a half-filled form survives here too
    expect(tablet.locator("#sq-sus input:checked")).to_have_count(5)
    tablet.click("#sq-submit")
    expect(tablet.locator("#sq-error")).to_have_text("Items 6, 7, 8, 9 and 10 are not answered.")
    for item in range(6, 11):
        tablet.check(f"#sus-{item}-3")
    tablet.click("#sq-submit")
    expect(tablet.locator("#pf-done")).to_contain_text("Thank you")
    apis = {re.sub(r"^https?://[^/]+", "", url) for url in requests if "/api/" in url}
    assert apis == {"/api/form"}

    # Used once: the same link again opens nothing.
    tablet.goto(f"{server.base_url}/form/#{link['code']}")
    expect(tablet.locator("#pf-error")).to_contain_text("submitted or closed")
    expect(tablet.locator("#pf-code")).to_be_visible()

    # A typed code opens the participant's TLX in their own order.
    tlx = make_link(server, participant, "tlx")
    tablet.fill("#pf-code", tlx["code"].lower())
    tablet.click("#pf-open")
    expect(tablet.locator("h1")).to_have_text("NASA-TLX · Gesture")
    with server.client(admin=True) as api:
        forms = api.get(f"/api/study/participants/{participant['id']}/questionnaires/forms"
                        ).json()
    assert shown_pairs(tablet) == [(p["first"], p["second"]) for p in forms["tlx"]["pairs"]]
    expect(tablet.locator("a")).to_have_count(0)
    context.close()

    with server.client(admin=True) as api:
        status = api.get(f"/api/study/participants/{participant['id']}/questionnaires/status"
                         ).json()["questionnaires"]
    assert [q["status"] for q in status if q["interface"] == "gesture"] == ["answered", "later"]
