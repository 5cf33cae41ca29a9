"""Courses over the API: the catalogue with its geometry, the course set up on a rig with
its live state, and switching a rig's course between trials.

- `GET /api/courses`: every course (built-in and the lab's), geometry included.
- `GET /api/rigs/{rig}/course`: the rig's course, `{"course": null}` without one; on a
  simulated rig also its live state (pins touched or knocked, gates passed, timer).
- `PUT /api/rigs/{rig}/course {"course": "slalom"}` (or null for none): refused with 409
  while a trial runs on the rig. The course starts afresh; the simulated robot is put on
  its start pose if it stands still (a moving robot is never made to jump: its timer
  then runs from the switch, the robot being outside the start zone).
"""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException
from pydantic import BaseModel, Field

from server.api.auth import require_admin
from server.api.rest import app_state, get_rig
from server.api.rig_responses import CourseList, RigCourse, RigCourseSet
from server.app import WristPilot
from server.control.rig import Rig
from server.sim.course import load_courses
from server.study.auto_scoring import install_course

router = APIRouter(prefix="/api", dependencies=[Depends(require_admin)])
State = Annotated[WristPilot, Depends(app_state)]


class CourseChoice(BaseModel):
    course: str | None = Field(max_length=64, description="a course's name, or null for none")


def setup_courses(state: WristPilot, rig: Rig) -> None:
    """At start: read the catalogue and set up the --course given (cli.serve checked it)."""
    state.courses = load_courses(state.config.data_dir)
    name = state.config.course
    if name:
        install_course(rig, state.courses[name])


def describe(rig: Rig) -> dict:
    if rig.course is None:
        return {"rig": rig.name, "course": None, "scoring": None, "state": None}
    return {"rig": rig.name, **rig.course.detail()}


@router.get("/courses", response_model=CourseList, response_model_exclude_unset=True)
async def list_courses(state: State) -> dict:
    return {"courses": [course.to_json() for course in state.courses.values()]}


@router.get("/rigs/{rig}/course", response_model=RigCourse, response_model_exclude_unset=True)
async def rig_course(rig: Annotated[Rig, Depends(get_rig)]) -> dict:
    return describe(rig)


@router.put("/rigs/{rig}/course", response_model=RigCourseSet, response_model_exclude_unset=True)
async def set_rig_course(body: CourseChoice, rig: Annotated[Rig, Depends(get_rig)],
                         state: State) -> dict:
    course = None
    if body.course is not None:
        course = state.courses.get(body.course)
        if course is None:
            raise HTTPException(422, detail=f"course: no course called {body.course!r}; "
                                            f"available: {', '.join(state.courses)}")
    running = await asyncio.to_thread(state.study.running_trial, rig.name)
    if running is not None or rig.name in state.telemetry_writers:
        which = f"trial {running['id']}" if running else "a trial"
        raise HTTPException(409, detail=f"course: {which} is running on rig {rig.name}; "
                                        "stop or abort it before switching the course")
    v, omega = rig.driver.velocity
    if abs(v) > 1e-9 or abs(omega) > 1e-9:
        # A course laid under a moving robot could put its walls across the robot, and
        # the world lets a robot that overlaps something move on out of it: through it.
        raise HTTPException(409, detail=f"course: the robot on rig {rig.name} is moving; "
                                        "stop it before switching the course")
    moved = install_course(rig, course)
    return {**describe(rig), "robot_reset": moved}
