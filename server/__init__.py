"""WristPilot: drive a mobile robot by wrist motion read by a smartwatch."""

__version__ = "0.1.0"
