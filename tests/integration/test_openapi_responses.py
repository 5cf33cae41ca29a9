"""The REST API documents its answers, not only its requests: every operation's success
response in /openapi.json has a schema that names its fields, and what representative
routes answer (a study, a participant's run sheet, a trial, the rig's state, the
template sets, the streamed telemetry and recording, signing in) validates against the
schema documented for it and has the keys it had before the response models were
declared (the literal lists below were taken from the server before that change, in
the order it gives them)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import httpx
import jsonschema_rs  # schemathesis's validator (a dev dependency, through schemathesis)
import pytest

from server.api.app import create_app
from server.config import ServerConfig
from server.db.accounts import AccountStore
from server.db.engine import make_engine, session_factory
from tests.support.recordings import performances_csv
from tests.support.server import ADMIN_TOKEN, InProcessServer, copy_sqlite

OPENAPI = create_app(ServerConfig(database_url="sqlite://", admin_token=ADMIN_TOKEN)).openapi()
METHODS = ("get", "post", "put", "patch", "delete")

# The keys as the server gave them before the response models, in its order.
STUDY_KEYS = ["id", "name", "interfaces", "courses", "penalty_per_pin_s", "counterbalancing",
              "notes", "timing", "created_at", "participants"]
PARTICIPANT_KEYS = ["id", "study_id", "code", "number", "age_band", "handedness", "hand",
                    "prior_experience", "consent_at", "notes", "trials"]
TRIAL_COUNT_KEYS = ["planned", "running", "completed", "aborted", "interrupted"]
RUN_SHEET_KEYS = ["participant", "study", "trials", "questionnaires", "session",
                  "server_time"]
TRIAL_KEYS = ["id", "participant_id", "participant", "number", "order_index", "interface",
              "course", "attempt", "state", "rig", "session_id", "started_at", "ended_at",
              "travel_time_s", "pins", "penalty_s", "total_time_s", "counted", "abort_reason",
              "reorder_reason", "notes", "source", "course_time_s", "manual_time_s", "timing",
              "corrected", "original", "correction_reason", "redo_reason"]
QUESTIONNAIRE_ENTRY_KEYS = ["interface", "instrument", "due", "answered", "skipped",
                            "skip_reason", "status"]
SETUP_KEYS = ["course", "hand", "at_start", "estop", "timing"]
RIG_KEYS = ["rig", "mode", "v", "omega", "pose", "watch", "stale", "estop", "input", "remote",
            "armed", "arming", "wrist", "driver", "fault", "limits", "last_gesture",
            "templates", "recording", "course", "trial", "t"]
COURSE_SUMMARY_KEYS = ["name", "kind", "scoring", "pins_touched", "targets_left",
                       "gates_passed", "timer", "finished"]
TEMPLATE_SET_KEYS = ["id", "created_at", "participant", "hand", "method", "active",
                     "recordings", "gestures", "templates", "report"]
RECORDING_KEYS = ["id", "created_at", "rig", "participant", "hand", "gestures", "repetitions",
                  "status", "samples", "epochs", "period_s", "prompts"]
TELEMETRY_KEYS = ["trial_id", "columns", "rows", "data", "events"]


def operations() -> Iterator[tuple[str, str, dict[str, Any]]]:
    for path, item in OPENAPI["paths"].items():
        for method in METHODS:
            if method in item:
                yield method, path, item[method]


def resolve(schema: dict[str, Any]) -> dict[str, Any]:
    """A component's schema for a $ref to it (the schema itself otherwise)."""
    ref = schema.get("$ref")
    if isinstance(ref, str):
        return OPENAPI["components"]["schemas"][ref.rsplit("/", 1)[-1]]
    return schema


def test_every_operation_documents_a_schema_for_its_answer() -> None:
    problems = []
    for method, path, operation in operations():
        where = f"{method.upper()} {path}"
        successes = {code: r for code, r in operation["responses"].items()
                     if code.startswith("2")}
        if not successes:
            problems.append(f"{where}: no 2xx response")
        for code, response in successes.items():
            content = response.get("content") or {}
            if not content:
                problems.append(f"{where} {code}: no content")
            for media_type, body in content.items():
                schema = body.get("schema") or {}
                if not schema:
                    problems.append(f"{where} {code} {media_type}: empty schema")
                elif "#/$defs/" in json.dumps(schema):
                    # A model's own $defs, pasted under `content`, point nowhere here.
                    problems.append(f"{where} {code} {media_type}: unresolvable $ref")
                elif media_type == "application/json" and not resolve(schema).get(
                        "properties"):
                    # `-> dict` gave {"type": "object", "additionalProperties": true}:
                    # a schema, but one that says nothing of the answer.
                    problems.append(f"{where} {code}: the JSON answer's fields are not "
                                    f"described ({schema})")
    assert not problems, "\n".join(problems)
    assert sum(1 for _ in operations()) >= 50  # the walk saw the API, not an empty one


def documented(method: str, path: str, status: int) -> jsonschema_rs.Validator:
    """A validator of the JSON answer documented for the operation and status."""
    schema = OPENAPI["paths"][path][method]["responses"][str(status)]["content"][
        "application/json"]["schema"]
    return jsonschema_rs.Draft202012Validator({**schema, "components": OPENAPI["components"]})


def answer(client: httpx.Client, method: str, path: str, status: int = 200,
           url: str | None = None, **kwargs: Any) -> Any:
    """Call the route `path` (at `url` when it has parameters) and check that the answer
    has the status and validates against the schema documented for it."""
    response = client.request(method, url or path, **kwargs)
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/json")
    body = response.json()
    errors = [f"{e.instance_path}: {e.message}"
              for e in documented(method.lower(), path, status).iter_errors(body)]
    assert not errors, f"{method} {url or path}: {errors}"
    return body


def test_representative_answers_match_their_schema_and_keep_their_keys(app_server) -> None:
    with app_server.client(admin=True) as api:
        answer(api, "PUT", "/api/rigs/{rig}/course", url="/api/rigs/sim/course",
               json={"course": "slalom"})
        # Interfaces that need no watch or remote held on the rig to start a trial.
        study = answer(api, "POST", "/api/study/studies", 201,
                       json={"name": "Typed", "interfaces": ["joystick", "keyboard"],
                             "courses": ["slalom"], "timing": "manual"})
        assert list(study) == STUDY_KEYS
        assert study["penalty_per_pin_s"] == 5.0 and study["participants"] == 0
        url = f"/api/study/studies/{study['id']}"
        assert list(answer(api, "GET", "/api/study/studies/{study_id}", url=url)) == STUDY_KEYS

        participant = answer(api, "POST", "/api/study/studies/{study_id}/participants", 201,
                             url=f"{url}/participants", json={"consent": True})
        assert list(participant) == PARTICIPANT_KEYS
        sheet = answer(api, "GET", "/api/study/participants/{participant_id}/run-sheet",
                       url=f"/api/study/participants/{participant['id']}/run-sheet")
        assert list(sheet) == RUN_SHEET_KEYS
        assert list(sheet["participant"]) == PARTICIPANT_KEYS
        assert list(sheet["participant"]["trials"]) == TRIAL_COUNT_KEYS
        assert list(sheet["study"]) == STUDY_KEYS
        assert [list(t) for t in sheet["trials"]] == [TRIAL_KEYS] * 2
        assert [list(q) for q in sheet["questionnaires"]] == [QUESTIONNAIRE_ENTRY_KEYS] * 4
        assert sheet["session"] is None and isinstance(sheet["participant"]["number"], int)

        trial_id = sheet["trials"][0]["id"]
        trial_url = f"/api/study/trials/{trial_id}"
        trial = answer(api, "GET", "/api/study/trials/{trial_id}", url=trial_url)
        assert list(trial) == [*TRIAL_KEYS, "server_time"]
        started = answer(api, "POST", "/api/study/trials/{trial_id}/start",
                         url=f"{trial_url}/start", json={"rig": "sim"})
        assert list(started) == [*TRIAL_KEYS, "server_time", "setup"]
        assert list(started["setup"]) == SETUP_KEYS

        rig = answer(api, "GET", "/api/rigs/{rig}", url="/api/rigs/sim")
        assert list(rig) == RIG_KEYS
        assert list(rig["pose"]) == ["x", "y", "theta"]
        assert list(rig["watch"]) == ["connected", "device", "hand"]
        # The driver's optional keys stay out when it has none, as before.
        assert list(rig["driver"]) == ["kind", "status", "speed_source"]
        assert list(rig["course"]) == COURSE_SUMMARY_KEYS
        assert list(rig["templates"]) == ["source", "participant", "problems"]
        assert rig["remote"] is None and rig["fault"] is None and rig["recording"] is None
        running = answer(api, "GET", "/api/study/rigs/{rig}/running",
                         url="/api/study/rigs/sim/running")
        assert list(running["trial"]) == [*TRIAL_KEYS, "server_time"]

        stopped = answer(api, "POST", "/api/study/trials/{trial_id}/stop",
                         url=f"{trial_url}/stop", json={"pins": 1})
        assert list(stopped) == TRIAL_KEYS and stopped["pins"] == 1
        telemetry = answer(api, "GET", "/api/study/trials/{trial_id}/telemetry",
                           url=f"{trial_url}/telemetry")
        assert list(telemetry) == TELEMETRY_KEYS
        assert list(telemetry["data"]) == telemetry["columns"]

        imported = answer(api, "POST", "/api/recordings/import", 201,
                          params={"participant": "P01"}, content=performances_csv(31),
                          headers={"Content-Type": "text/csv"})
        assert list(imported) == RECORDING_KEYS
        recording = answer(api, "GET", "/api/recordings/{recording_id}",
                           url=f"/api/recordings/{imported['id']}")
        assert list(recording) == [*RECORDING_KEYS, "columns", "data"]
        answer(api, "POST", "/api/template-sets", 201,
               json={"recordings": [imported["id"]], "participant": "P01"})
        sets = answer(api, "GET", "/api/template-sets")
        assert list(sets) == ["template_sets"]
        assert [list(s) for s in sets["template_sets"]] == [TEMPLATE_SET_KEYS]


@pytest.fixture
def accounts_server(tmp_path, migrated_sqlite) -> Iterator[InProcessServer]:
    """The app in process, over a copy of the migrated database with one account."""
    database = tmp_path / "data" / "wristpilot.db"
    copy_sqlite(migrated_sqlite, database)
    engine = make_engine(f"sqlite:///{database.resolve()}")
    AccountStore(session_factory(engine)).add_user("alice", "correct horse battery")
    engine.dispose()
    server = InProcessServer(tmp_path / "data").start()
    yield server
    server.stop()


def test_sign_in_answers_match_their_schema(accounts_server) -> None:
    with httpx.Client(base_url=accounts_server.base_url, timeout=10) as client:
        signed_in = answer(client, "POST", "/api/auth/login",
                           json={"username": "alice", "password": "correct horse battery"})
        assert list(signed_in) == ["username", "csrf_token", "expires_at"]
        me = answer(client, "GET", "/api/auth/me")
        assert list(me) == ["name", "via", "csrf_token", "expires_at"]
        assert answer(client, "POST", "/api/auth/logout",
                      headers={"X-CSRF-Token": signed_in["csrf_token"]}) == {
                          "signed_out": True}
    with accounts_server.client(admin=True) as admin:
        # The admin token has no session: no CSRF token or expiry, and no nulls for them.
        assert answer(admin, "GET", "/api/auth/me") == {"name": "admin", "via": "token"}
