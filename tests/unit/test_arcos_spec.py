"""The --robot p2os:... syntax (server/robots/factory.py): devices, simulator addresses,
options in SI units, and clear refusals. Building a driver opens nothing."""

import math

import pytest

from server.robots.factory import make_driver
from server.robots.p2os import P2osDriver


def test_serial_device_and_simulator_address():
    driver = make_driver("p2os:/dev/ttyUSB0")
    assert isinstance(driver, P2osDriver)
    assert driver.target == "/dev/ttyUSB0" and driver.options.baud == 9600
    assert driver.status.status == "disconnected"
    assert make_driver("p2os:socket://127.0.0.1:8101").target == "socket://127.0.0.1:8101"


def test_options():
    driver = make_driver("p2os:/dev/ttyS1?baud=38400&max_v=0.5&max_omega=1.2&accel=0.8"
                         "&decel=1.5&rot_accel=2&rot_decel=4")
    o = driver.options
    assert (o.baud, o.max_linear, o.max_angular) == (38400, 0.5, 1.2)
    assert (o.accel, o.decel, o.rot_accel, o.rot_decel) == (0.8, 1.5, 2.0, 4.0)
    assert (driver.max_linear, driver.max_angular) == (0.5, 1.2)


def test_default_limits_are_the_p3at_ones():
    driver = make_driver("p2os:/dev/ttyUSB0")
    assert driver.max_linear == pytest.approx(0.7)
    assert math.degrees(driver.max_angular) < 300  # below the firmware's limit


@pytest.mark.parametrize(("spec", "message"), [
    ("p2os:", "give a serial device"),
    ("p2os:socket://localhost", "expected socket://host:port"),
    ("p2os:socket://:8101", "expected socket://host:port"),
    ("p2os:/dev/ttyUSB0?speed=3", "unknown option 'speed'"),
    ("p2os:/dev/ttyUSB0?baud=fast", "baud must be a positive integer"),
    ("p2os:/dev/ttyUSB0?max_v=0", "max_v must be a positive number"),
    ("p2os:/dev/ttyUSB0?accel=inf", "accel must be a positive number"),
    ("pioneer:/dev/ttyUSB0", "expected sim, p2os"),
])
def test_bad_specs_are_refused_with_the_reason(spec, message):
    with pytest.raises(ValueError, match=message):
        make_driver(spec)
