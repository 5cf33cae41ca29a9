"""The watch wire protocol (server/api/protocol.py): every bad frame gets the documented
error code and a detail naming the field (docs/design.md, the watch protocol)."""

import json

import numpy as np
import pytest

from server.api.protocol import (
    MAX_ACCEL,
    MAX_FRAME_BYTES,
    MAX_RATE,
    PROTOCOL_VERSION,
    Hello,
    Imu,
    Ping,
    ProtocolError,
    parse_frame,
    parse_hello,
    parse_imu,
    parse_ping,
)

HELLO = {"type": "hello", "protocol": 1, "token": "tok-123", "hand": "right",
         "device": "Galaxy Watch, Samsung Internet"}


def row(t=1000.0, ax=0.1, ay=-0.2, az=9.8, gx=0.01, gy=0.02, gz=-0.03):
    return [t, ax, ay, az, gx, gy, gz]


def imu(seq=1, samples=None):
    return {"type": "imu", "seq": seq,
            "samples": samples if samples is not None else [row(1000.0), row(1016.0)]}


def error_of(call, *args):
    with pytest.raises(ProtocolError) as info:
        call(*args)
    return info.value


def imu_error(text, last_seq=-1, last_t=float("-inf")):
    """The ProtocolError for an imu frame given as text, wherever it is caught."""
    with pytest.raises(ProtocolError) as info:
        parse_imu(parse_frame(text), last_seq, last_t)
    return info.value


# Valid frames ---------------------------------------------------------------------------


def test_valid_hello():
    message = parse_frame(json.dumps(HELLO))
    hello = parse_hello(message)
    assert hello == Hello("tok-123", "right", "Galaxy Watch, Samsung Internet")
    assert PROTOCOL_VERSION == 1


def test_hello_defaults_and_left_hand():
    assert parse_hello({"type": "hello", "protocol": 1, "token": "t"}) == Hello("t", "right", "")
    assert parse_hello({**HELLO, "hand": "left"}).hand == "left"


def test_hello_device_text_is_truncated():
    hello = parse_hello({**HELLO, "device": "x" * 5000})
    assert 0 < len(hello.device) <= 200


def test_valid_imu():
    samples = [row(1000.0 + 16 * i, gx=0.1 * i) for i in range(50)]
    message = parse_frame(json.dumps(imu(7, samples)))
    result = parse_imu(message, 6, 900.0)
    assert isinstance(result, Imu)
    assert result.seq == 7
    assert result.samples.shape == (50, 7)
    np.testing.assert_array_equal(result.samples, np.array(samples))


def test_valid_imu_with_integers_and_limits():
    samples = [[0, 0, 0, 9, 0, 0, 0], [5, MAX_ACCEL, -MAX_ACCEL, 0.0, MAX_RATE, -MAX_RATE, 0]]
    result = parse_imu(parse_frame(json.dumps(imu(0, samples))), -1, float("-inf"))
    assert result.samples.dtype == float
    assert result.samples[1, 1] == MAX_ACCEL


def test_equal_times_are_allowed():
    result = parse_imu(imu(2, [row(1000.0), row(1000.0)]), 1, 1000.0)
    assert len(result.samples) == 2


def test_valid_ping():
    assert parse_ping(parse_frame('{"type": "ping", "t": 12345.5}')) == Ping(12345.5)
    assert parse_ping({"type": "ping", "t": 7}) == Ping(7.0)


def test_unknown_type_is_still_a_frame():
    # parse_frame only checks the envelope; the socket answers unknown types.
    assert parse_frame('{"type": "telemetry"}') == {"type": "telemetry"}


# The envelope ---------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["", "{", "not json", '{"type": "imu",}', "[1, 2"])
def test_malformed_json(text):
    error = error_of(parse_frame, text)
    assert error.code == "invalid_message"
    assert "JSON" in error.detail


@pytest.mark.parametrize("text", ["[]", "[1, 2]", '"hello"', "42", "null", "true"])
def test_non_object(text):
    error = error_of(parse_frame, text)
    assert error.code == "invalid_message"
    assert "object" in error.detail


@pytest.mark.parametrize("text", ["{}", '{"seq": 1}', '{"type": 5}', '{"type": null}',
                                  '{"type": ["imu"]}'])
def test_missing_or_bad_type(text):
    error = error_of(parse_frame, text)
    assert error.code == "invalid_message"
    assert error.detail.startswith("type")


def test_binary_frame():
    error = error_of(parse_frame, json.dumps(HELLO).encode())
    assert error.code == "invalid_message"
    assert "binary" in error.detail


def test_oversized_frame():
    text = json.dumps({**HELLO, "device": "x" * MAX_FRAME_BYTES})
    error = error_of(parse_frame, text)
    assert error.code == "too_large"
    assert str(MAX_FRAME_BYTES) in error.detail


def test_frame_at_the_limit_is_accepted():
    base = json.dumps({**HELLO, "device": ""})
    text = json.dumps({**HELLO, "device": "x" * (MAX_FRAME_BYTES - len(base))})
    assert len(text.encode()) == MAX_FRAME_BYTES
    assert parse_frame(text)["type"] == "hello"


def test_oversized_frame_is_measured_in_bytes():
    # 2-byte UTF-8 characters: under the limit in characters, over it in bytes.
    text = json.dumps({**HELLO, "device": "\u00e9" * (MAX_FRAME_BYTES * 3 // 4)},
                      ensure_ascii=False)
    assert len(text) < MAX_FRAME_BYTES < len(text.encode())
    assert error_of(parse_frame, text).code == "too_large"


def test_deep_nesting_is_an_error_not_a_crash():
    text = '{"type": "imu", "x": ' + "[" * 8000 + "]" * 8000 + "}"
    assert len(text) <= MAX_FRAME_BYTES
    assert error_of(parse_frame, text).code == "invalid_message"


def test_error_frame_shape():
    error = error_of(parse_frame, "[]")
    assert error.frame() == {"type": "error", "code": "invalid_message",
                             "detail": error.detail}


# Hello ----------------------------------------------------------------------------------


def test_first_frame_not_hello():
    error = error_of(parse_hello, imu())
    assert error.code == "invalid_message"
    assert "hello" in error.detail


@pytest.mark.parametrize("version", [0, 2, 99])
def test_hello_with_wrong_protocol_version(version):
    error = error_of(parse_hello, {**HELLO, "protocol": version})
    assert error.code == "protocol_version"
    assert error.detail.startswith("protocol")


@pytest.mark.parametrize("version", ["1", 1.0, True, None])
def test_hello_with_a_protocol_that_is_not_an_integer(version):
    error = error_of(parse_hello, {**HELLO, "protocol": version})
    assert error.code == "invalid_message"
    assert error.detail.startswith("protocol")


def test_hello_without_protocol():
    message = dict(HELLO)
    del message["protocol"]
    assert error_of(parse_hello, message).detail.startswith("protocol")


@pytest.mark.parametrize("token", [None, "", 42, ["t"]])
def test_hello_without_token_is_unauthorized(token):
    message = dict(HELLO)
    if token is None:
        del message["token"]
    else:
        message["token"] = token
    error = error_of(parse_hello, message)
    assert error.code == "unauthorized"
    assert error.detail.startswith("token")


@pytest.mark.parametrize("hand", ["Right", "both", "", 1, None, ["left"]])
def test_hello_with_a_bad_hand(hand):
    error = error_of(parse_hello, {**HELLO, "hand": hand})
    assert error.code == "invalid_message"
    assert error.detail.startswith("hand")


def test_hello_with_a_device_that_is_not_text():
    error = error_of(parse_hello, {**HELLO, "device": {"model": "x"}})
    assert error.code == "invalid_message"
    assert error.detail.startswith("device")


# Imu ------------------------------------------------------------------------------------


@pytest.mark.parametrize("value, j", [("1.0", 1), (True, 2), (False, 4), (None, 5), ([1], 3),
                                      ({"x": 1}, 6), ("1000", 0), (True, 0)])
def test_sample_values_of_the_wrong_type(value, j):
    samples = [row(1000.0), row(1016.0)]
    samples[1][j] = value
    error = error_of(parse_imu, imu(1, samples), -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith(f"samples[1][{j}]")
    assert "not a number" in error.detail


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999", "-1e999"])
@pytest.mark.parametrize("j", [0, 2, 5])
def test_non_finite_values(literal, j):
    cells = [repr(v) for v in row(1016.0)]
    cells[j] = literal
    text = ('{"type": "imu", "seq": 3, "samples": [' + json.dumps(row(1000.0)) + ", ["
            + ", ".join(cells) + "]]}")
    error = imu_error(text)
    assert error.code == "invalid_message"
    assert error.detail == f"samples[1][{j}]: not a finite number"


@pytest.mark.parametrize("j", [0, 1, 4])
def test_huge_integer_is_rejected_not_a_crash(j):
    # A JSON integer too big for a float: valid JSON that must be refused cleanly.
    cells = [repr(v) for v in row(1016.0)]
    cells[j] = "9" * 400
    text = '{"type": "imu", "seq": 3, "samples": [[' + ", ".join(cells) + "]]}"
    error = imu_error(text)
    assert error.code == "invalid_message"
    assert error.detail.startswith(f"samples[0][{j}]")


def test_integer_with_too_many_digits_is_rejected_not_a_crash():
    # Beyond Python's int-from-string limit (4300 digits), yet well within the frame size.
    text = '{"type": "imu", "seq": 3, "samples": [[' + "1" * 5000 + ", 0, 0, 9, 0, 0, 0]]}"
    assert len(text) < MAX_FRAME_BYTES
    with pytest.raises(ProtocolError) as info:
        parse_frame(text)
    assert info.value.code == "invalid_message"


@pytest.mark.parametrize("j", [1, 2, 3])
@pytest.mark.parametrize("sign", [1, -1])
def test_acceleration_beyond_16_g(j, sign):
    g = 9.80665
    samples = [row(1000.0)]
    samples[0][j] = sign * 15.99 * g
    assert parse_imu(imu(1, samples), -1, float("-inf")).samples[0, j] == sign * 15.99 * g
    samples[0][j] = sign * 16.01 * g
    error = error_of(parse_imu, imu(1, samples), -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith(f"samples[0][{j}]")
    assert "16 g" in error.detail


@pytest.mark.parametrize("j", [4, 5, 6])
@pytest.mark.parametrize("sign", [1, -1])
def test_angular_rate_beyond_35_rad_s(j, sign):
    samples = [row(1000.0)]
    samples[0][j] = sign * 34.9
    assert parse_imu(imu(1, samples), -1, float("-inf")).samples[0, j] == sign * 34.9
    samples[0][j] = sign * 35.1
    error = error_of(parse_imu, imu(1, samples), -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith(f"samples[0][{j}]")
    assert "angular rate" in error.detail


@pytest.mark.parametrize("n", [0, 51])
def test_batch_size(n):
    samples = [row(1000.0 + i) for i in range(n)]
    error = error_of(parse_imu, imu(1, samples), -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith("samples")


@pytest.mark.parametrize("samples", [None, "rows", {"0": []}, 5])
def test_samples_not_a_list(samples):
    message = {"type": "imu", "seq": 1}
    if samples is not None:
        message["samples"] = samples
    error = error_of(parse_imu, message, -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith("samples")


@pytest.mark.parametrize("bad", [[1000.0, 0, 0, 9.8, 0, 0], [1000.0, 0, 0, 9.8, 0, 0, 0, 0], [],
                                 "1000,0,0,9.8,0,0,0", 1000.0])
def test_rows_of_the_wrong_shape(bad):
    samples = [row(990.0), row(995.0), bad]
    error = error_of(parse_imu, imu(1, samples), -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith("samples[2]")


def test_time_going_backwards_within_a_batch():
    samples = [row(1000.0), row(1016.0), row(1010.0), row(1040.0)]
    error = error_of(parse_imu, imu(1, samples), -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith("samples[2][0]")
    assert "backwards" in error.detail


def test_time_before_the_previous_batch():
    error = error_of(parse_imu, imu(5, [row(990.0), row(1006.0)]), 4, 1000.0)
    assert error.code == "invalid_message"
    assert error.detail.startswith("samples[0][0]")


def test_negative_time():
    error = error_of(parse_imu, imu(1, [row(-5.0)]), -1, float("-inf"))
    assert error.detail.startswith("samples[0][0]")


@pytest.mark.parametrize("seq, last", [(4, 4), (3, 4), (0, 0)])
def test_seq_not_increasing(seq, last):
    error = error_of(parse_imu, imu(seq), last, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith("seq")


@pytest.mark.parametrize("seq", [None, -1, "5", 5.0, True])
def test_seq_of_the_wrong_type(seq):
    message = imu(1)
    if seq is None:
        del message["seq"]
    else:
        message["seq"] = seq
    error = error_of(parse_imu, message, -1, float("-inf"))
    assert error.code == "invalid_message"
    assert error.detail.startswith("seq")


def test_first_batch_with_seq_zero():
    assert parse_imu(imu(0), -1, float("-inf")).seq == 0


# Ping -----------------------------------------------------------------------------------


@pytest.mark.parametrize("t", ['"5"', "true", "null", "NaN", "Infinity", "1e999", "[1]"])
def test_ping_with_a_bad_time(t):
    error = error_of(parse_ping, parse_frame('{"type": "ping", "t": ' + t + "}"))
    assert error.code == "invalid_message"
    assert error.detail.startswith("t:")


def test_ping_without_time():
    assert error_of(parse_ping, {"type": "ping"}).detail.startswith("t:")


def test_ping_with_a_huge_integer_is_rejected_not_a_crash():
    message = parse_frame('{"type": "ping", "t": ' + "9" * 400 + "}")
    assert error_of(parse_ping, message).detail.startswith("t:")
