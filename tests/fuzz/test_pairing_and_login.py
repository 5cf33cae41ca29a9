"""Fuzzing the two endpoints open to anyone, POST /api/pair and POST /api/auth/login,
with generated bodies: any JSON, objects with the right fields of the wrong types,
well-formed wrong codes and passwords, invalid JSON, binary, odd content types.

Never a 5xx: every answer is a 4xx with a JSON `detail` sentence (429 once the failure
rate limit is reached is fine), or, for a pairing body that happens to hold the current
code, a token. The server stays up and logs no traceback.
"""

from __future__ import annotations

import json

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzz.conftest import FuzzedServer, examples
from tests.fuzz.frames import dumps, json_values, unicode_text

CONTENT_TYPES = st.sampled_from([
    "application/json", "application/json; charset=utf-8", "application/json; charset=latin-1",
    "text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", "",
    "application/\u00e9".encode("latin-1")])


def bodies(fields: dict[str, st.SearchStrategy]) -> st.SearchStrategy[bytes]:
    """Request bodies: objects with these fields (each maybe missing, maybe of any
    JSON type), any JSON, text that is no JSON, bytes that are no UTF-8."""
    objects = st.fixed_dictionaries({}, optional={
        name: strategy | json_values for name, strategy in fields.items()})
    extra = st.dictionaries(unicode_text, json_values, max_size=3)
    return st.one_of(
        objects.map(lambda d: dumps(d).encode()),
        st.builds(lambda d, e: dumps({**e, **d}).encode(), objects,
                  extra),
        json_values.map(lambda v: dumps(v).encode()),
        st.text(max_size=80).map(str.encode),
        st.binary(max_size=200),
        st.just(b""),
    )


def check_answer(response, allow_ok: bool = False) -> None:  # noqa: ANN001
    assert response.status_code < 500, (response.status_code, response.text)
    if allow_ok and response.status_code == 200:
        assert {"token", "rig"} <= set(response.json())
        return
    assert 400 <= response.status_code < 500, (response.status_code, response.text)
    detail = response.json().get("detail")
    assert isinstance(detail, str) and detail, response.text
    if response.status_code == 429:
        assert response.headers.get("retry-after") or "wait" in detail


@settings(max_examples=examples(300))
@given(body=bodies({"code": st.from_regex(r"\A[0-9]{6}\Z") | unicode_text,
                    "rig": st.sampled_from(["sim", "nope", ""]) | unicode_text,
                    "device": st.text(max_size=250) | unicode_text}),
       content_type=CONTENT_TYPES)
def test_pairing_never_fails_on_the_server(fuzzed: FuzzedServer, body: bytes,
                                           content_type: str | bytes) -> None:
    headers = {"Content-Type": content_type} if content_type else {}
    response = fuzzed.anonymous.post("/api/pair", content=body, headers=headers)
    check_answer(response, allow_ok=True)
    fuzzed.check_healthy()


@settings(max_examples=examples(300))
@given(body=bodies({"username": st.text(max_size=70) | unicode_text,
                    "password": st.text(max_size=80) | unicode_text}),
       content_type=CONTENT_TYPES)
def test_login_never_fails_on_the_server(fuzzed: FuzzedServer, body: bytes,
                                         content_type: str | bytes) -> None:
    headers = {"Content-Type": content_type} if content_type else {}
    response = fuzzed.anonymous.post("/api/auth/login", content=body, headers=headers)
    check_answer(response)
    fuzzed.check_healthy()


def test_the_endpoints_still_work_after_the_fuzzing(fuzzed: FuzzedServer) -> None:
    """A wrong sign-in is still refused as documented (401, or 429 while the limit on
    failures from this address holds)."""
    wrong = fuzzed.anonymous.post("/api/auth/login", json={"username": "nobody",
                                                            "password": "x"})
    assert wrong.status_code in (401, 429) and json.loads(wrong.text)["detail"]
    fuzzed.check_healthy()
