"""Questionnaires as the run sheet's procedure, over the app served in process: after an
interface block the next Start waits (409 naming the forms) until its SUS and NASA-TLX
are saved or skipped with a reason; a skip without one is refused and records nothing;
a TLX form with ratings missing names them; each participant's pair order is their own
and stable, and saved with their choices; a participant link opens one form, submits it
once, and opens nothing else; every save and skip is audited with its account."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from sqlalchemy import update

from server.db.accounts import AccountStore
from server.db.engine import make_engine, session_factory
from server.db.models import QuestionnaireLink
from server.study.questionnaires import TLX_PAIR_KEYS, TLX_SUBSCALES, pair_key
from server.study.study_store import StudyStore

# Interfaces that need no watch or remote at Start (server/study/trial_runner.py), two
# courses per block; Start to Stop, as these trials never leave the start zone.
STUDY = {"interfaces": ["gesture", "keypad"], "courses": ["slalom", "targets"],
         "timing": "manual"}
RATINGS = {"mental": 50, "physical": 20, "temporal": 40, "performance": 30, "effort": 60,
           "frustration": 10}
SUS = {"items": [4, 2, 4, 2, 4, 2, 4, 2, 4, 2]}
QUESTIONNAIRE_ACTIONS = ("questionnaire", "skip_questionnaire", "questionnaire_link")


@pytest.fixture
def server(app_server):
    return app_server


@pytest.fixture
def store(server):
    """The server's own database, read beside it (the audit trail has no route yet)."""
    engine = make_engine(f"sqlite:///{server.database.resolve()}")
    yield StudyStore(session_factory(engine))
    engine.dispose()


def questionnaire_audit(store, study: dict) -> list[dict]:
    return [e for e in store.audit(study["id"]) if e["action"] in QUESTIONNAIRE_ACTIONS]


def make_participant(api, name: str = "Forms") -> tuple[dict, dict]:
    study = api.post("/api/study/studies", json={"name": name, **STUDY})
    assert study.status_code == 201, study.text
    participant = api.post(f"/api/study/studies/{study.json()['id']}/participants",
                           json={"consent": True})
    assert participant.status_code == 201, participant.text
    return study.json(), participant.json()


def trials(api, participant: dict) -> list[dict]:
    return api.get(f"/api/study/participants/{participant['id']}/run-sheet").json()["trials"]


def run(api, trial_id: int) -> None:
    started = api.post(f"/api/study/trials/{trial_id}/start", json={"rig": "sim"})
    assert started.status_code == 200, started.text
    stopped = api.post(f"/api/study/trials/{trial_id}/stop", json={"pins": 0})
    assert stopped.status_code == 200, stopped.text


def status(api, participant: dict) -> dict[tuple[str, str], dict]:
    response = api.get(f"/api/study/participants/{participant['id']}/questionnaires/status")
    assert response.status_code == 200, response.text
    return {(q["interface"], q["instrument"]): q for q in response.json()["questionnaires"]}


def tlx_answers(forms: dict, ratings: dict | None = None) -> dict:
    """Every pair answered with its left-hand subscale, in the order shown."""
    return {"ratings": RATINGS if ratings is None else ratings,
            "pairs": {p["key"]: p["first"] for p in forms["tlx"]["pairs"]}}


def forms_of(api, participant: dict) -> dict:
    response = api.get(f"/api/study/participants/{participant['id']}/questionnaires/forms")
    assert response.status_code == 200, response.text
    return response.json()


def first_block(api, participant: dict) -> tuple[str, list[dict], list[dict]]:
    sheet = trials(api, participant)
    first = sheet[0]["interface"]
    return (first, [t for t in sheet if t["interface"] == first],
            [t for t in sheet if t["interface"] != first])


def test_start_after_a_block_waits_for_its_questionnaires(api, store):
    study, participant = make_participant(api)
    interface, block, rest = first_block(api, participant)
    assert [q["status"] for q in status(api, participant).values()] == ["later"] * 4
    for trial in block:
        run(api, trial["id"])
    due = status(api, participant)
    assert due[(interface, "sus")]["status"] == due[(interface, "tlx")]["status"] == "due"
    assert all(q["status"] == "later" for (i, _), q in due.items() if i != interface)

    held = api.post(f"/api/study/trials/{rest[0]['id']}/start", json={"rig": "sim"})
    assert held.status_code == 409
    detail = held.json()["detail"]
    assert f"SUS for {interface}" in detail and f"NASA-TLX for {interface}" in detail
    assert api.get(f"/api/study/trials/{rest[0]['id']}").json()["state"] == "planned"
    assert api.get("/api/study/rigs/sim/running").json()["trial"] is None

    # A redo inside the finished block is not held up by the block's own forms.
    redo = api.post(f"/api/study/trials/{block[0]['id']}/redo",
                    json={"reason": "the robot clipped a pin"}).json()
    run(api, redo["id"])

    url = f"/api/study/participants/{participant['id']}/questionnaires"
    saved = api.post(f"{url}/answers", json={"interface": interface, "instrument": "sus",
                                             "answers": SUS})
    assert saved.status_code == 201, saved.text
    still = api.post(f"/api/study/trials/{rest[0]['id']}/start", json={"rig": "sim"})
    assert still.status_code == 409
    assert "NASA-TLX" in still.json()["detail"] and "SUS for" not in still.json()["detail"]

    audit_before = store.audit(study["id"])
    for reason in ("", "   "):
        refused = api.post(f"{url}/skips", json={"interface": interface, "instrument": "tlx",
                                                 "reason": reason})
        assert refused.status_code == 422 and "reason" in refused.json()["detail"]
    missing = api.post(f"{url}/skips", json={"interface": interface, "instrument": "tlx"})
    assert missing.status_code == 422
    assert store.audit(study["id"]) == audit_before
    assert status(api, participant)[(interface, "tlx")]["status"] == "due"

    skipped = api.post(f"{url}/skips", json={"interface": interface, "instrument": "tlx",
                                             "reason": "participant felt unwell"})
    assert skipped.status_code == 201, skipped.text
    now = status(api, participant)
    assert now[(interface, "sus")]["status"] == "answered"
    assert now[(interface, "tlx")]["status"] == "skipped"
    assert now[(interface, "tlx")]["skip_reason"] == "participant felt unwell"
    assert now[(interface, "tlx")]["skipped"] is True

    run(api, rest[0]["id"])  # the gate is open
    answered_twice = api.post(f"{url}/skips", json={"interface": interface,
                                                    "instrument": "sus", "reason": "x"})
    assert answered_twice.status_code == 409

    entries = store.audit(study["id"])
    mine = [e for e in entries if e["action"] in QUESTIONNAIRE_ACTIONS]
    assert [(e["action"], e["account"]) for e in mine] == [
        ("questionnaire", "admin"), ("skip_questionnaire", "admin")]
    assert mine[0]["target"] == f"participant {participant['code']}"
    assert mine[0]["after"]["answers"] == SUS and mine[0]["after"]["score"] == 75.0
    assert mine[1]["after"]["reason"] == "participant felt unwell"


def test_missing_ratings_are_named_and_nothing_is_saved(api, store):
    study, participant = make_participant(api)
    forms = forms_of(api, participant)
    url = f"/api/study/participants/{participant['id']}/questionnaires/answers"
    partial = {k: v for k, v in RATINGS.items() if k not in ("mental", "effort")}
    refused = api.post(url, json={"interface": "gesture", "instrument": "tlx",
                                  "answers": tlx_answers(forms, partial)})
    assert refused.status_code == 422
    body = refused.json()
    assert "Mental Demand" in body["detail"] and "Effort" in body["detail"]
    assert "missing" in body["detail"] and body["field"] == "ratings.mental"
    unset = api.post(url, json={"interface": "gesture", "instrument": "tlx", "answers":
                                tlx_answers(forms, {**RATINGS, "temporal": None})})
    assert unset.status_code == 422 and "Temporal Demand" in unset.json()["detail"]
    assert api.get(f"/api/study/participants/{participant['id']}/questionnaires"
                   ).json()["responses"] == []
    assert questionnaire_audit(store, study) == []


def test_each_participant_has_a_stable_pair_order_saved_with_the_choices(api):
    study, first = make_participant(api)
    second = api.post(f"/api/study/studies/{study['id']}/participants",
                      json={"consent": True}).json()
    orders = []
    for participant in (first, second):
        forms = forms_of(api, participant)
        pairs = [(p["first"], p["second"]) for p in forms["tlx"]["pairs"]]
        assert sorted(pair_key(*p) for p in pairs) == sorted(TLX_PAIR_KEYS)
        assert forms["tlx"]["default"] is None
        assert [(p["first"], p["second"]) for p in forms_of(api, participant)["tlx"]["pairs"]
                ] == pairs  # stable on reload
        orders.append(pairs)
    assert orders[0] != orders[1]

    answers = tlx_answers(forms_of(api, first))
    saved = api.post(f"/api/study/participants/{first['id']}/questionnaires/answers",
                     json={"interface": "keypad", "instrument": "tlx", "answers": answers})
    assert saved.status_code == 201, saved.text
    stored = saved.json()["answers"]
    assert [tuple(p) for p in stored["pair_order"]] == orders[0]
    assert stored["pairs"] == answers["pairs"]
    assert list(stored["pairs"]) == [pair_key(*p) for p in orders[0]]  # as given, in order
    assert stored["ratings"] == RATINGS
    assert sum(stored["tallies"].values()) == 15 and set(stored["tallies"]) == set(TLX_SUBSCALES)


def make_link(api, participant: dict, instrument: str = "tlx", **extra) -> dict:
    response = api.post(f"/api/study/participants/{participant['id']}/questionnaires/links",
                        json={"interface": "gesture", "instrument": instrument, **extra})
    assert response.status_code == 201, response.text
    return response.json()


def test_a_participant_link_opens_one_form_once(api, server, store):
    study, participant = make_participant(api)
    link = make_link(api, participant)
    assert link["path"] == f"/form/#{link['code'].replace('-', '')}"
    with server.client() as tablet:
        assert tablet.get("/api/form").status_code == 401
        for wrong in ("0000-0000-0000", "nonsense", "x" * 200):
            assert tablet.get("/api/form", headers={"X-Form-Code": wrong}).status_code == 401
        code = {"X-Form-Code": link["code"].lower()}  # as typed: case and dashes do not matter
        form = tablet.get("/api/form", headers=code)
        assert form.status_code == 200, form.text
        body = form.json()
        assert (body["participant"], body["interface"], body["instrument"]) == (
            participant["code"], "gesture", "tlx")
        assert body["form"]["pairs"] == forms_of(api, participant)["tlx"]["pairs"]

        # The code opens nothing else, however it is sent.
        for headers in (code, {"Authorization": f"Bearer {link['code']}"}):
            for path in ("/api/study/studies", f"/api/study/participants/{participant['id']}"
                         "/run-sheet", "/api/rigs/sim"):
                assert tablet.get(path, headers=headers).status_code == 401
        assert tablet.post(f"/api/study/participants/{participant['id']}/questionnaires/"
                           "answers", headers=code, json={}).status_code == 401

        answers = {"ratings": RATINGS, "pairs": {p["key"]: p["second"]
                                                 for p in body["form"]["pairs"]}}
        bad = tablet.post("/api/form", headers=code,
                          json={"answers": {**answers, "ratings": {"mental": 50}}})
        assert bad.status_code == 422 and "Physical Demand" in bad.json()["detail"]
        wrong = tablet.post("/api/form", headers={"X-Form-Code": "ZZZZ-ZZZZ-ZZZZ"},
                            json={"answers": answers})
        assert wrong.status_code == 401
        assert store.questionnaires(participant["id"]) == []

        done = tablet.post("/api/form", headers=code, json={"answers": answers})
        assert done.status_code == 201, done.text
        assert "score" not in done.json()
        again = tablet.post("/api/form", headers=code, json={"answers": answers})
        assert again.status_code == 403
        assert tablet.get("/api/form", headers=code).status_code == 403
    saved = store.questionnaires(participant["id"])
    assert len(saved) == 1 and saved[0]["answers"]["pairs"] == answers["pairs"]
    assert status(api, participant)[("gesture", "tlx")]["status"] == "answered"
    entries = [e for e in store.audit(study["id"]) if e["action"] == "questionnaire"]
    assert [e["account"] for e in entries] == ["participant"]


def test_expired_replaced_and_closed_links_record_nothing(api, server, store):
    _, participant = make_participant(api)
    sus = {"answers": SUS}
    expired = make_link(api, participant, "sus", expires_in_s=60)
    engine = make_engine(f"sqlite:///{server.database.resolve()}")
    try:
        with session_factory(engine).begin() as session:
            session.execute(update(QuestionnaireLink).values(
                expires_at=datetime.now(UTC) - timedelta(seconds=1)))
    finally:
        engine.dispose()
    replaced = make_link(api, participant, "sus")
    newest = make_link(api, participant, "sus")
    with server.client() as tablet:
        for link in (expired, replaced):
            headers = {"X-Form-Code": link["code"]}
            assert tablet.get("/api/form", headers=headers).status_code == 403
            assert tablet.post("/api/form", headers=headers, json=sus).status_code == 403
        assert store.questionnaires(participant["id"]) == []
        # Saved from the console meanwhile: the open link closes.
        saved = api.post(f"/api/study/participants/{participant['id']}/questionnaires/answers",
                         json={"interface": "gesture", "instrument": "sus", **sus})
        assert saved.status_code == 201
        headers = {"X-Form-Code": newest["code"]}
        assert tablet.post("/api/form", headers=headers, json=sus).status_code == 403
    assert len(store.questionnaires(participant["id"])) == 1
    too_long = api.post(f"/api/study/participants/{participant['id']}/questionnaires/links",
                        json={"interface": "gesture", "instrument": "sus",
                              "expires_in_s": 10**6})
    assert too_long.status_code == 422 and "expires_in_s" in too_long.json()["detail"]
    unknown = api.post(f"/api/study/participants/{participant['id']}/questionnaires/links",
                       json={"interface": "joystick", "instrument": "sus"})
    assert unknown.status_code == 422 and "interface" in unknown.json()["detail"]


def test_the_participant_page_is_served_alone(server):
    with server.client() as tablet:
        page = tablet.get("/form/")
        assert page.status_code == 200 and page.headers["cache-control"] == "no-store"
        assert "participant_form.js" in page.text and "<a " not in page.text
        assert tablet.get("/form", follow_redirects=False).headers["location"] == "/form/"


def test_wrong_codes_are_rate_limited(server):
    with server.client() as tablet:
        codes = [tablet.get("/api/form", headers={"X-Form-Code": "0000-0000-0000"}
                            ).status_code for _ in range(25)]
    assert codes[:20] == [401] * 20 and codes[-1] == 429


def test_a_signed_in_experimenter_is_named_in_the_audit(api, server, store):
    study, participant = make_participant(api)
    engine = make_engine(f"sqlite:///{server.database.resolve()}")
    try:
        AccountStore(session_factory(engine)).add_user("erin", "a long enough password")
    finally:
        engine.dispose()
    with server.client() as console:
        login = console.post("/api/auth/login", json={"username": "erin",
                                                      "password": "a long enough password"})
        assert login.status_code == 200, login.text
        csrf = {"X-CSRF-Token": login.json()["csrf_token"]}
        url = f"/api/study/participants/{participant['id']}/questionnaires"
        skipped = console.post(f"{url}/skips", headers=csrf, json={
            "interface": "keypad", "instrument": "sus", "reason": "ran out of time"})
        assert skipped.status_code == 201, skipped.text
        assert skipped.json()["account"] == "erin"
        link = console.post(f"{url}/links", headers=csrf,
                            json={"interface": "keypad", "instrument": "tlx"})
        assert link.status_code == 201
    actions = [(e["action"], e["account"]) for e in questionnaire_audit(store, study)]
    assert actions == [("skip_questionnaire", "erin"), ("questionnaire_link", "erin")]
