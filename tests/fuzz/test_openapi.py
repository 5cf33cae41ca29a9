"""Schemathesis against the server's /openapi.json: every operation of the REST API with
generated valid and invalid parameters and bodies, as the admin (the bearer token on
every request), over HTTP to a real server.

The schema is the app's own, built at collection time without a server (schemathesis'
lazy pytest loader does not run on this pytest); the first test checks that the real
server serves exactly that document at /openapi.json, so it is what is tested.

Checks: never a 5xx (not_a_server_error); the Content-Type is the one documented;
successful answers conform to the response schema; every error answer is JSON with a
`detail` sentence (the server's error contract, which FastAPI's generated schema does
not describe: it documents 422 as a list of errors). The server is this module's own,
so operations that change it (e-stop, mode, control, study data) disturb no other test.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import requests
import schemathesis
from hypothesis import settings
from schemathesis import checks

from server.api.app import create_app
from server.config import ServerConfig
from tests.fuzz.conftest import FuzzedServer, examples, start_server
from tests.support.server import ADMIN_TOKEN

AUTH = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
EXAMPLES_PER_OPERATION = 20

OPENAPI = create_app(ServerConfig(database_url="sqlite://", admin_token=ADMIN_TOKEN)).openapi()
_config = schemathesis.Config()
_config.projects.default.generation.update(deterministic=True)
schema = schemathesis.openapi.from_dict(OPENAPI, config=_config)


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FuzzedServer]:
    """The module's server, with a study, two participants (and so trials) and a paired
    device, so that small ids name something and the handlers behind them are reached."""
    process = start_server(tmp_path_factory.mktemp("openapi") / "data")
    server = FuzzedServer(process)
    try:
        study = server.client.post("/api/study/studies", json={"name": "fuzz"})
        assert study.status_code == 201, study.text
        for code in ("P01", "P02"):
            added = server.client.post(f"/api/study/studies/{study.json()['id']}/participants",
                                       json={"code": code, "consent": True})
            assert added.status_code == 201, added.text
        process.pair()
        yield server
    finally:
        server.close()


@pytest.fixture(scope="module")
def session() -> Iterator[requests.Session]:
    with requests.Session() as s:
        yield s


def test_the_server_serves_the_schema_under_test(api: FuzzedServer) -> None:
    with api.process.client() as client:
        served = client.get("/openapi.json")
    assert served.status_code == 200
    assert served.json() == OPENAPI


@schema.parametrize()
@settings(max_examples=examples(EXAMPLES_PER_OPERATION))
def test_no_server_error_and_documented_answers(case, api: FuzzedServer,  # noqa: ANN001
                                                session: requests.Session) -> None:
    response = case.call(base_url=api.process.base_url, session=session, headers=AUTH,
                         timeout=10)
    case.validate_response(response, checks=[checks.not_a_server_error,
                                             checks.content_type_conformance], headers=AUTH)
    if response.status_code < 400:
        case.validate_response(response, checks=[checks.response_schema_conformance],
                               headers=AUTH)
    else:
        body = response.json()
        assert isinstance(body.get("detail"), str) and body["detail"], body


def test_ids_beyond_64_bits_are_refused_not_a_server_error(api: FuzzedServer) -> None:
    """What schemathesis found first: ids (in a path or a body) beyond SQLite's 64-bit
    integers raised OverflowError, a 500."""
    huge = 10**22
    for method, path, body in (("GET", f"/api/study/studies/{huge}", None),
                               ("POST", f"/api/study/trials/{huge}/stop", {"pins": 1}),
                               ("POST", "/api/template-sets", {"recordings": [huge, 1, 2]}),
                               ("POST", f"/api/devices/{huge}/revoke", None)):
        response = api.client.request(method, path, json=body)
        assert 400 <= response.status_code < 500, (path, response.status_code, response.text)
        assert response.json()["detail"], response.text
    api.check_healthy()


def test_server_survived_and_logged_no_traceback(api: FuzzedServer) -> None:
    api.check_healthy()
