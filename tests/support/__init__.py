"""Shared test support: a real server process, a watch client speaking the real
protocol, and synthetic motion streams from the wrist model."""
