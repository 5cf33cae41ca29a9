"""Response models of the rig routes (rest.py, courses.py, the rig's participant in
templates.py): health, the pairing code, a rig's state, the gesture log, paired
devices, and courses with their geometry and live state.

A rig's state is `Rig.state()` (server/control/rig.py), the driver's part
`DriverStatus.to_json()` (server/robots/base.py), a course's part `CourseRun.summary()`
and `detail()` (server/sim/course_run.py) and `Course.to_json()` (server/sim/course.py):
every key is declared here in their order. SI units: m, rad, m/s, rad/s, s; times `t`,
`at` and `since` are Unix epoch seconds."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from server.api.response_types import Number
from server.api.training_responses import RecordingProgress


class Health(BaseModel):
    status: str = Field(description='"ok"')
    version: str = Field(description="the server's version")


class PairingCode(BaseModel):
    code: str = Field(description="the rig's 6-digit pairing code")
    expires_in: Number = Field(description="seconds until the code is replaced, s")
    locked_for: Number = Field(description="seconds pairing stays locked after too many "
                                           "wrong codes (0 when it is not), s")


class Pose(BaseModel):
    x: Number = Field(description="m")
    y: Number = Field(description="m")
    theta: Number = Field(description="heading, rad")


class WatchLink(BaseModel):
    connected: bool = Field(description="a watch is connected to the rig")
    device: str | None = Field(description="what the connected watch says it is (its hello's "
                                           "device text); null without a watch")
    hand: str = Field(description="the wrist the watch is on (the rig's setting without "
                                  "a watch): right or left")


class RemoteHold(BaseModel):
    """The console's remote control, when it holds the rig."""

    held: bool = Field(description="the remote's drive control is held down")
    armed: bool = Field(description="the remote is armed to drive")


class WristAngles(BaseModel):
    roll: Number = Field(description="wrist roll, rad")
    pitch: Number = Field(description="wrist pitch, rad")


class DriverState(BaseModel):
    """The robot driver's status; the keys after `status` appear only when the driver
    knows them."""

    kind: str = Field(description="the driver: sim, p2os, rosbridge, ...")
    status: str = Field(description="connecting, connected, fault or disconnected")
    detail: str = Field(default="", description="why, for a fault or a disconnection")
    stopped_at: Number | None = Field(default=None, description=(
        "server monotonic time the robot last came to a stop, s"))
    target: str | None = Field(default=None, description="what the driver connects to "
                                                         "(device, URL)")
    robot: dict[str, Any] | None = Field(default=None, description=(
        "the robot's own description, e.g. name and subclass"))
    battery: Number | None = Field(default=None, description="battery voltage, V")
    stall: dict[str, Any] | None = Field(default=None, description=(
        '{"left": bool, "right": bool}: a wheel stalled'))
    bumpers: dict[str, Any] | None = Field(default=None, description=(
        '{"front": [segments pressed], "rear": [...]}'))
    motors_enabled: bool | None = None
    stop_button: bool | None = Field(default=None, description=(
        "the robot's own STOP button is pressed"))
    last_command: dict[str, Any] | None = Field(default=None, description=(
        'the last motion command sent: {"name", "v" (m/s), "omega" (rad/s), "at" '
        "(server monotonic s)}"))
    odometry: dict[str, Any] | None = Field(default=None, description=(
        'the robot\'s reported pose {"x", "y" (m), "theta" (rad)}'))
    speed_source: str | None = Field(default=None, description=(
        "where the velocity comes from: measured, or commanded (the robot reports no "
        "motion)"))


class Fault(BaseModel):
    reason: str | None = Field(description="why the robot cannot be driven")
    since: Number = Field(description="when the fault began, Unix epoch s")


class SpeedLimits(BaseModel):
    v_max: Number = Field(description="the top linear speed the wrist maps to, m/s")
    omega_max: Number = Field(description="the top turn rate the wrist maps to, rad/s")


class LastGesture(BaseModel):
    gesture: str
    at: Number = Field(description="Unix epoch s")
    score: Number = Field(description="the recogniser's score of the match")


class TemplateUse(BaseModel):
    source: str = Field(description="whose templates the rig recognises with: "
                                    "participant, shared or starters")
    participant: str | None = Field(description="the participant whose set the rig uses")
    problems: list[str] = Field(description="why sets before them in line could not be "
                                            "used")


class CourseTimer(BaseModel):
    running: bool
    elapsed_s: Number = Field(description="the course timer's reading, s")


class CourseSummary(BaseModel):
    """The course set up on the rig; the score's keys only where the course is scored
    automatically (a simulated rig)."""

    name: str
    kind: str = Field(description="slalom, targets, building, ...")
    scoring: str = Field(description="auto (a simulated world scores it) or manual")
    pins_touched: int | None = Field(default=None, description="null on a targets course")
    targets_left: int | None = Field(default=None, description="null unless a targets "
                                                               "course")
    gates_passed: int | None = Field(default=None, description="null on a targets course")
    timer: CourseTimer | None = None
    finished: bool | None = None


class RigTrial(BaseModel):
    """The study trial running on the rig, as the rig's state names it."""

    id: int
    number: int = Field(description="the trial's number on its participant's run sheet")
    participant: str = Field(description="the participant's code")
    interface: str
    course: str
    started_at: str = Field(description="ISO 8601, UTC")


class RigState(BaseModel):
    """A rig's state: mode, motion, the watch and remote, the driver, the course."""

    rig: str
    mode: str = Field(description="autonomous or teleoperated")
    v: Number = Field(description="the robot's linear velocity, m/s")
    omega: Number = Field(description="the robot's turn rate, rad/s")
    pose: Pose
    watch: WatchLink
    stale: bool = Field(description="the watch's input went silent (dead-man tripped)")
    estop: bool = Field(description="the e-stop is engaged")
    input: str = Field(description="the command source: watch or remote")
    remote: RemoteHold | None = Field(description="the console's remote control; null "
                                                  "when no remote holds the rig")
    armed: bool = Field(description="the wrist interlock is armed: wrist motion drives")
    arming: str = Field(description="the interlock's state")
    wrist: WristAngles
    driver: DriverState
    fault: Fault | None = Field(description="the robot's fault; null without one")
    limits: SpeedLimits
    last_gesture: LastGesture | None
    templates: TemplateUse
    recording: RecordingProgress | None = Field(description="the prompted recording "
                                                            "running on the rig")
    course: CourseSummary | None = Field(description="the course set up on the rig")
    trial: RigTrial | None = Field(default=None, description="the study trial running on "
                                                             "the rig; null if none (absent "
                                                             "from a rig that does not say)")
    t: Number = Field(description="when the state was taken, Unix epoch s")


class RigList(BaseModel):
    rigs: list[RigState]


class TakenFrom(BaseModel):
    taken_from: int | None = Field(description="the device the console took control from; "
                                               "null if no watch was on")


# Field order: taken_from first, as the handler gives it (pydantic takes the fields of
# the last base first).
class ControlTaken(RigState, TakenFrom):
    """The rig's state after the console took control."""


class GestureLogEntry(BaseModel):
    at: str = Field(description="ISO 8601, UTC")
    gesture: str
    score: Number = Field(description="the recogniser's score of the match")
    action: str = Field(description="what the gesture did")
    mode: str = Field(description="the mode after it")
    refused: str | None = Field(description="why the action was refused; null if not")


class GestureLog(BaseModel):
    gestures: list[GestureLogEntry] = Field(description="newest first")


class DeviceView(BaseModel):
    id: int
    rig: str
    description: str
    created_at: str = Field(description="ISO 8601, UTC")
    last_seen_at: str | None = Field(description="ISO 8601, UTC")
    revoked: bool
    device: str | None = Field(description="what the watch says it is (its hello's `device` "
                                           "text: model, browser) as of its last "
                                           "connection; null before it first connects")
    last_address: str | None = Field(description="the network address it last connected "
                                                 "from; null before it first connects")
    connected: bool = Field(description="the device is connected to its rig now")


class DeviceList(BaseModel):
    devices: list[DeviceView] = Field(description="revoked devices included, marked")


# Courses ------------------------------------------------------------------------------

class Rect(BaseModel):
    min: list[Number] = Field(description="[x, y] of the lower corner, m")
    max: list[Number] = Field(description="[x, y] of the upper corner, m")


class CourseStart(BaseModel):
    zone: Rect = Field(description="the start zone; leaving it starts the timer")
    pose: Pose = Field(description="where the robot starts")


class CourseGeometry(BaseModel):
    """A course as its file gives it (server/sim/course.py): coordinates in m."""

    name: str
    kind: str = Field(description="slalom, targets, building, ...")
    title: str
    description: str
    source: str = Field(description="builtin or lab")
    format: int = Field(description="the course file format's version")
    area: Rect
    start: CourseStart
    goal: Rect | None
    pin_radius: Number = Field(description="m")
    pins: list[list[Number]] = Field(description="[x, y] of each pin, m")
    walls: list[list[Number]] = Field(description="[ax, ay, bx, by] of each wall, m")
    gates: list[list[Number]] = Field(description="[ax, ay, bx, by] of each gate, in "
                                                  "order, m")


class CourseList(BaseModel):
    courses: list[CourseGeometry]


class Footprint(BaseModel):
    length: Number = Field(description="m")
    width: Number = Field(description="m")


class CourseClock(BaseModel):
    running: bool
    elapsed_s: Number = Field(description="s")
    stopped: bool = Field(description="the trial ended: the timer was stopped")


class CourseEvent(BaseModel):
    t: Number = Field(description="world time since the course was reset, s")
    kind: str = Field(description="left_start, reached_goal, pin_touched, pin_knocked, "
                                  "gate_passed or gate_out_of_order")
    index: int | None = Field(default=None, description="the pin or gate (only for those)")


class CourseLiveState(BaseModel):
    """The simulated course's score as it runs."""

    t: Number = Field(description="world time since the course was reset, s")
    timer: CourseClock
    finished: bool
    travel_time_s: Number | None = Field(description="the time from the start zone to the "
                                                     "goal, once finished, s")
    pins_touched: int | None = Field(description="null on a targets course")
    targets_remaining: int | None = Field(description="null unless a targets course")
    gates_passed: int
    gates_total: int
    touched_pins: list[int]
    knocked_pins: list[int]
    next_gate: int = Field(description="index of the next gate to pass")
    blocked: bool = Field(description="the last step ended against something")
    events: list[CourseEvent] = Field(description="the latest events (at most 200)")


class CourseFrame(BaseModel):
    """On a real robot: where the course's frame was zeroed."""

    origin: Pose = Field(description="the odometry pose at the confirmed start")
    zeroed_at: Number | None = Field(description="Unix epoch s")


class RigCourse(BaseModel):
    """The course set up on a rig (all null without one), with its live state on a
    simulated rig."""

    rig: str
    course: CourseGeometry | None
    scoring: str | None = Field(description="auto or manual; null without a course")
    robot: Footprint | None = Field(default=None, description=(
        "the simulated robot's footprint; null on a real robot; absent without a course"))
    state: CourseLiveState | None = Field(description="the live score; null unless scored "
                                                      "automatically")
    frame: CourseFrame | None = Field(default=None, description=(
        "only where there is no live score: the zeroed frame, or null"))


class RigCourseSet(RigCourse):
    robot_reset: bool = Field(description="the simulated robot was put on the course's "
                                          "start pose")
