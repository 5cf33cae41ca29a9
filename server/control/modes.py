"""The mode state machine: Autonomous <-> Teleoperated, driven by gestures and the API.

The system starts Autonomous (the robot runs its own program; with none it stands
still). The gesture-to-action mapping is configuration; by default Circle toggles the
mode and the other gestures are only acknowledged (and logged by the rig). While the
e-stop is engaged the mode is Autonomous and no gesture can leave it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum


class Mode(StrEnum):
    AUTONOMOUS = "autonomous"
    TELEOPERATED = "teleoperated"


class Action(StrEnum):
    TOGGLE_MODE = "toggle_mode"
    TELEOPERATE = "teleoperate"
    AUTONOMOUS = "autonomous"
    NONE = "none"


DEFAULT_GESTURE_ACTIONS = {
    "circle": Action.TOGGLE_MODE,
    "up": Action.NONE,
    "down": Action.NONE,
    "left": Action.NONE,
    "right": Action.NONE,
}


@dataclass(frozen=True)
class Transition:
    gesture: str
    action: Action
    mode: Mode
    changed: bool
    refused: str | None = None  # why an action was not carried out


@dataclass
class ModeMachine:
    actions: dict[str, Action] = field(default_factory=lambda: dict(DEFAULT_GESTURE_ACTIONS))
    mode: Mode = Mode.AUTONOMOUS
    estop: bool = False

    def on_gesture(self, gesture: str) -> Transition:
        action = self.actions.get(gesture, Action.NONE)
        target = {
            Action.TOGGLE_MODE: (Mode.AUTONOMOUS if self.mode is Mode.TELEOPERATED
                                 else Mode.TELEOPERATED),
            Action.TELEOPERATE: Mode.TELEOPERATED,
            Action.AUTONOMOUS: Mode.AUTONOMOUS,
            Action.NONE: self.mode,
        }[action]
        if target is Mode.TELEOPERATED and self.estop:
            return Transition(gesture, action, self.mode, False, refused="estop")
        changed = target is not self.mode
        self.mode = target
        return Transition(gesture, action, self.mode, changed)

    def request(self, mode: Mode) -> bool:
        """The experimenter's switch. False if refused (e-stop engaged)."""
        if mode is Mode.TELEOPERATED and self.estop:
            return False
        self.mode = mode
        return True

    def set_estop(self, engaged: bool) -> None:
        self.estop = engaged
        if engaged:
            self.mode = Mode.AUTONOMOUS
