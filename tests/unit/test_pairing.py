"""Pairing codes and device tokens (server/db/pairing.py)."""

import re
import time

import pytest

from server.db.pairing import PairingCodes, new_code, new_token, token_hash


def wrong_code(codes):
    return "000000" if codes.peek().code != "000000" else "111111"


def test_code_is_six_digits():
    for _ in range(200):
        assert re.fullmatch(r"[0-9]{6}", new_code())
    assert re.fullmatch(r"[0-9]{6}", PairingCodes().peek().code)


def test_initial_code_is_used():
    assert PairingCodes(initial="424242").peek().code == "424242"


def test_redeem_works_once_and_the_code_rotates():
    codes = PairingCodes(initial="123456")
    assert codes.redeem("123456", "10.0.0.2") is True
    assert codes.peek().code != "123456"
    assert codes.redeem("123456", "10.0.0.3") is False
    fresh = codes.peek().code
    assert re.fullmatch(r"[0-9]{6}", fresh)
    assert codes.redeem(fresh, "10.0.0.3") is True


def test_wrong_codes_are_rate_limited_per_client():
    codes = PairingCodes(initial="123456", max_failures=5)
    bad = "654321"
    for i in range(5):
        assert not codes.rate_limited("10.0.0.2"), i
        assert codes.redeem(bad, "10.0.0.2") is False
    assert codes.rate_limited("10.0.0.2")
    assert not codes.rate_limited("10.0.0.9")  # another client is not affected
    # The code itself is still good (a handful of guesses does not spend it).
    assert codes.peek().code == "123456"
    assert codes.redeem("123456", "10.0.0.9") is True


def test_rate_limit_lapses_after_the_failure_window():
    codes = PairingCodes(max_failures=2, failure_window=0.05)
    for _ in range(2):
        codes.redeem(wrong_code(codes), "c")
    assert codes.rate_limited("c")
    time.sleep(0.1)
    assert not codes.rate_limited("c")


def test_many_wrong_guesses_from_many_clients_lock_the_rig_and_keep_the_code():
    # Someone else's guesses must not replace the code the user is typing: pairing for
    # the rig is locked instead, for every address, the right code included.
    codes = PairingCodes(initial="123456", max_failures=5, rig_max_failures=20)
    for i in range(20):
        assert codes.locked_for() == 0.0, i
        codes.redeem("654321", f"10.0.1.{i % 4}")
    assert codes.peek().code == "123456"
    assert 0.0 < codes.locked_for() <= codes.rig_limiter.window
    assert not codes.rate_limited("10.0.9.9")  # a new address is not the limit...
    assert codes.locked_for() > 0.0  # ...the rig's lock is


def test_more_addresses_do_not_buy_more_guesses():
    codes = PairingCodes(initial="123456", max_failures=5, rig_max_failures=20)
    for i in range(20):
        codes.redeem("654321", f"10.0.2.{i}")  # one guess from each of 20 addresses
    assert codes.locked_for() > 0.0


def test_the_rig_lock_lapses_after_its_window():
    codes = PairingCodes(initial="123456", rig_max_failures=3, rig_window=0.05)
    for i in range(3):
        codes.redeem("654321", f"c{i}")
    assert codes.locked_for() > 0.0
    time.sleep(0.1)
    assert codes.locked_for() == 0.0
    assert codes.redeem("123456", "c0") is True


def test_a_code_is_spent_only_when_spent():
    # The pairing route checks the code, saves the device, then spends the code: a
    # pairing the database refused leaves the code as it was.
    codes = PairingCodes(initial="123456")
    assert codes.matches("123456")
    assert codes.peek().code == "123456"
    codes.spend("123456")
    assert codes.peek().code != "123456"
    fresh = codes.peek().code
    codes.spend("123456")  # an old code spends nothing
    assert codes.peek().code == fresh


def test_an_expired_code_rotates():
    codes = PairingCodes(ttl=0.05, initial="123456")
    assert codes.peek().code == "123456"
    time.sleep(0.1)
    assert codes.redeem("123456", "10.0.0.2") is False
    fresh = codes.peek()
    assert fresh.code != "123456"
    assert fresh.expires_at > time.monotonic()


def test_expiry_is_ttl_from_now():
    before = time.monotonic()
    codes = PairingCodes(ttl=600.0)
    assert before + 600.0 <= codes.peek().expires_at <= time.monotonic() + 600.0


@pytest.mark.parametrize("code", ["12345", "1234567", "", "abcdef", " 123456"])
def test_malformed_codes_are_wrong(code):
    codes = PairingCodes(initial="123456")
    assert codes.redeem(code, "c") is False
    assert codes.peek().code == "123456"


@pytest.mark.parametrize("code", ["\u0661\u0662\u0663\u0664\u0665\u0666", "12345\u00e9"])
def test_non_ascii_codes_are_wrong_not_a_crash(code):
    # Arabic-Indic digits match the REST model's \d{6} pattern and reach redeem().
    codes = PairingCodes(initial="123456")
    assert codes.redeem(code, "c") is False


def test_token_hash_is_sha256_hex():
    # FIPS 180-2 test vector.
    assert token_hash("abc") == ("ba7816bf8f01cfea414140de5dae2223"
                                 "b00361a396177a9cb410ff61f20015ad")
    token = new_token()
    digest = token_hash(token)
    assert re.fullmatch(r"[0-9a-f]{64}", digest)
    assert token_hash(token) == digest
    assert token not in digest


def test_tokens_are_random_and_long():
    tokens = {new_token() for _ in range(100)}
    assert len(tokens) == 100
    assert all(len(t) >= 40 for t in tokens)
    assert len({token_hash(t) for t in tokens}) == 100
