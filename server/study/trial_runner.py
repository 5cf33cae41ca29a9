"""The trial runner's set-up at Start: a trial runs only on a rig made ready for it.

Before a trial is recorded as started (server/app.py's WristPilot.start_trial calls
`prepare_trial` first), the rig is checked and set up:

- refused (StudyConflict, HTTP 409, the message naming why; nothing is recorded, the
  trial stays planned): a trial that is not planned or whose participant has not
  consented; a trial after an interface block whose SUS or NASA-TLX is due, neither
  saved nor skipped with a reason (server/study/questionnaire_records.py: the run
  sheet's questionnaires are part of its order; a redo within the block is not held
  up); another trial running on the rig; a course this server does not have; a
  robot that cannot be driven (not connected, a driver fault) or that is moving; a
  smartwatch trial without a connected watch (or with one worn on the other wrist than
  the participant's), a remote trial without the remote page holding control; on a real
  robot, a start without the experimenter's confirmation that the robot stands at the
  course's start (`at_start_confirmed`).
- set up: the participant's template set and wrist on the rig (WristPilot.load_templates
  with rig.participant set); the trial's course on the rig; on the simulated robot the
  robot put on the course's start pose with the course afresh (server/study/
  auto_scoring.py's install_course/reset_course) and, unless the remote drives, the rig
  Autonomous so that the participant's Circle starts the drive; on a real robot nothing is
  moved: the course frame is zeroed where the robot stands. The e-stop is left as it is:
  only the experimenter releases it.

Which input an interface needs comes from its name: one with "watch" in it (smartwatch,
watch) needs the watch, one with "remote" in it the remote page; others need neither.
"""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING

from server.control.modes import Mode
from server.control.rig import Rig
from server.robots.sim import SimDriver
from server.study.auto_scoring import install_course, reset_course, standing_still
from server.study.study_store import HANDS, StudyConflict

if TYPE_CHECKING:
    from server.app import WristPilot


def input_of(interface: str) -> str | None:
    """"watch", "remote" or None: what the interface drives the robot with."""
    name = interface.lower()
    if "watch" in name:
        return "watch"
    if "remote" in name:
        return "remote"
    return None




async def prepare_trial(app: WristPilot, trial_id: int, rig: Rig,
                        at_start_confirmed: bool = False) -> dict:
    """Check the rig can run the trial and set it up (see the module's docstring); what
    was set up: {"course", "hand", "at_start": "placed" | "confirmed", "estop",
    "timing"}. Raises StudyConflict (or StudyNotFound) with nothing changed in the
    database."""
    setup = await asyncio.to_thread(app.study.trial_setup, trial_id)
    trial, participant = setup["trial"], setup["participant"]
    number, where = trial["number"], f"rig {rig.name}"
    if trial["state"] != "planned":
        raise StudyConflict(f"trial {number}: it is {trial['state']}; only a planned trial "
                            "can start (use redo for another attempt)")
    if not participant["consent"]:
        raise StudyConflict(f"participant {participant['code']}: record consent before "
                            "running trials")
    holding = await asyncio.to_thread(app.study.questionnaires_holding, trial_id)
    if holding:
        raise StudyConflict(app.study.holding_message(number, holding))
    running = await asyncio.to_thread(app.study.running_trial, rig.name)
    if running is not None or rig.name in app.telemetry_writers:
        which = f"trial {running['id']}" if running else "a trial"
        raise StudyConflict(f"{where}: {which} is running on it; stop or abort it first")
    course = app.courses.get(trial["course"])
    if course is None:
        raise StudyConflict(f"course: trial {number} is on course {trial['course']!r}, "
                            f"which this server does not have (it has: "
                            f"{', '.join(app.courses) or 'none'}); add the course to the "
                            "data directory's courses/ and restart")
    problem = rig.drive_refusal()
    if problem is not None:
        raise StudyConflict(f"{where}: the robot cannot run the trial: {problem}")
    if not standing_still(rig):
        raise StudyConflict(f"{where}: the robot is moving; stop it before starting "
                            "the trial")
    needs = input_of(trial["interface"])
    watch = rig.watch
    if needs == "watch" and watch is None:
        raise StudyConflict(f"input: trial {number} is a {trial['interface']} trial and no "
                            f"watch is connected to {where}; put the watch on the "
                            "participant's wrist and open the WristPilot app on it")
    if needs == "remote" and rig.remote_owner is None:
        raise StudyConflict(f"input: trial {number} is a {trial['interface']} trial and the "
                            f"remote page does not hold control of {where}; open the "
                            "remote page and take control")
    hand = participant["hand"]
    if needs == "watch" and watch is not None and hand in HANDS and watch.hand != hand:
        raise StudyConflict(f"wrist: participant {participant['code']} wears the watch on "
                            f"the {hand} wrist, the connected watch says {watch.hand}; set "
                            "the wrist in the watch app or change the participant's")
    simulated = isinstance(rig.driver, SimDriver)
    if not simulated and not at_start_confirmed:
        raise StudyConflict(f"at start: {where} drives a real robot, which the server "
                            f"cannot move to the start: place it at the start of course "
                            f"{course.name!r} and confirm it stands there "
                            "(at_start_confirmed)")

    if hand not in HANDS:
        hand = watch.hand if watch is not None else "right"
    rig.participant = participant["code"]
    await app.load_templates(rig, hand)
    if watch is None:
        # The next watch's hello sets it again; a stick-free rig recognises for this wrist.
        rig.controller.settings.wrist.hand = hand
    if needs != "remote":
        await rig.request_mode(Mode.AUTONOMOUS)
    run = rig.course
    if run is None or run.course.name != course.name:
        placed = install_course(rig, course)
    else:
        placed = reset_course(rig)
    if simulated and not placed:
        raise StudyConflict(f"{where}: the robot began to move during the set-up; stop it "
                            "and start the trial again")
    if not simulated and rig.course is not None:
        rig.course.zero_frame(rig.driver.pose)
    return {"course": course.name, "hand": hand,
            "at_start": "placed" if simulated else "confirmed",
            "estop": bool(rig.state()["estop"]), "timing": setup["study"]["timing"]}
