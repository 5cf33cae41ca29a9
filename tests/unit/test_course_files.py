"""Course files (server/sim/course.py): the built-in courses, a lab's own courses in the
data directory, and the strict validation of bad files, each refused with a message that
names the file and the problem."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from server.cli import main
from server.sim.course import (
    BUILTIN_DIR,
    CourseError,
    load_course_file,
    load_courses,
    parse_course,
)
from server.sim.geometry import Segment, wall_conflict

GOOD = {
    "format": 1, "kind": "building", "title": "Two rooms",
    "area": {"min": [0, 0], "max": [8, 4]},
    "start": {"zone": {"min": [0, 0], "max": [1.5, 2]},
              "pose": {"x": 0.75, "y": 1.0, "theta": 0.0}},
    "goal": {"min": [6.5, 2.5], "max": [8, 4]},
    "walls": [[4, 0, 4, 1.5], [4, 2.5, 4, 4],  # a wall with a door, T on the area's edge
              [0, 2, 2, 2], [2, 2, 2, 3]],  # an L corner
    "gates": [[4, 1.5, 4, 2.5]],
}


def write(folder: Path, name: str, data: object) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def refused(tmp_path: Path, data: object, name: str = "lab-course") -> str:
    path = write(tmp_path / "courses", name, data)
    with pytest.raises(CourseError) as caught:
        load_course_file(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: "), message  # names the file first
    return message


def changed(**fields) -> dict:
    data = copy.deepcopy(GOOD)
    for key, value in fields.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


# The built-in courses ------------------------------------------------------------------

def test_the_built_in_courses_are_the_papers_three():
    courses = load_courses()
    assert list(courses) == ["building", "slalom", "targets"]
    slalom = courses["slalom"]
    assert slalom.kind == "slalom" and slalom.source == "builtin"
    assert (slalom.area.width, slalom.area.height) == (9.0, 3.3)
    assert len(slalom.pins) == 7 and slalom.goal is not None
    assert slalom.start_zone.contains(*slalom.start_pose[:2])
    targets = courses["targets"]
    assert len(targets.pins) == 7 and targets.goal is None and targets.pins_are_targets
    assert (targets.area.width, targets.area.height) == (9.0, 3.3)
    building = courses["building"]
    assert len(building.walls) >= 4 and len(building.gates) >= 2 and building.goal


def test_to_json_gives_the_geometry():
    slalom = load_courses()["slalom"].to_json()
    assert slalom["name"] == "slalom" and slalom["kind"] == "slalom"
    assert slalom["area"] == {"min": [0.0, 0.0], "max": [9.0, 3.3]}
    assert slalom["start"]["pose"] == {"x": 0.5, "y": 1.65, "theta": 0.0}
    assert len(slalom["pins"]) == 7 and slalom["pin_radius"] == 0.05
    assert slalom["walls"] == [] and slalom["gates"] == []
    json.dumps(slalom, allow_nan=False)


def test_a_lab_course_adds_to_and_replaces_the_built_in_ones(tmp_path):
    write(tmp_path / "courses", "two-rooms", GOOD)
    lab_slalom = json.loads((BUILTIN_DIR / "slalom.json").read_text())
    lab_slalom["title"] = "Our slalom"
    write(tmp_path / "courses", "slalom", lab_slalom)
    courses = load_courses(tmp_path)
    assert list(courses) == ["building", "slalom", "targets", "two-rooms"]
    assert courses["slalom"].title == "Our slalom" and courses["slalom"].source == "lab"
    assert courses["two-rooms"].source == "lab" and courses["building"].source == "builtin"


def test_walls_meeting_at_ends_and_t_junctions_are_fine():
    course = parse_course(GOOD, "two-rooms")
    assert len(course.walls) == 4


# Bad files -----------------------------------------------------------------------------

def test_collinear_overlapping_walls_are_refused(tmp_path):
    message = refused(tmp_path, changed(walls=[[0, 2, 2, 2], [1.5, 2, 3, 2]]))
    assert "walls[0] and walls[1] overlap" in message


def test_crossing_walls_are_refused(tmp_path):
    message = refused(tmp_path, changed(walls=[[2, 1.5, 2, 3.5], [1.5, 3, 3, 3]]))
    assert "walls[0] and walls[1] cross at (2.000, 3.000)" in message


def test_a_wall_poking_past_a_t_junction_is_a_crossing(tmp_path):
    message = refused(tmp_path, changed(walls=[[0, 2, 3, 2], [2, 2.5, 2, 1.99]]))
    assert "cross" in message


def test_pins_outside_the_area_are_refused(tmp_path):
    message = refused(tmp_path, changed(pins=[[3, 1], [9.5, 1]]))
    assert "pins[1]" in message and "not inside the area" in message
    # A pin whose disc sticks out past the edge is outside too.
    assert "pins[0]" in refused(tmp_path, changed(pins=[[3, 0.02]]))


def test_a_course_without_a_goal_is_refused(tmp_path):
    message = refused(tmp_path, changed(goal=None))
    assert "goal: missing" in message
    slalom = json.loads((BUILTIN_DIR / "slalom.json").read_text())
    del slalom["goal"]
    assert "goal: missing (a slalom course needs it)" in refused(tmp_path, slalom)


def test_a_start_zone_outside_the_area_is_refused(tmp_path):
    data = changed()
    data["start"]["zone"] = {"min": [-1, 0], "max": [1.5, 2]}
    assert "start.zone" in refused(tmp_path, data)


def test_a_start_pose_inside_a_wall_is_refused(tmp_path):
    data = changed()
    data["start"]["zone"] = {"min": [3, 0], "max": [5, 1.5]}
    data["start"]["pose"] = {"x": 3.9, "y": 0.8, "theta": 0.0}
    message = refused(tmp_path, data)
    assert "start.pose" in message and "inside walls[0]" in message


def test_a_start_pose_off_the_start_zone_or_sticking_out_of_the_area_is_refused(tmp_path):
    data = changed()
    data["start"]["pose"] = {"x": 3.0, "y": 1.0, "theta": 0.0}
    assert "not inside the start zone" in refused(tmp_path, data)
    data["start"]["pose"] = {"x": 0.1, "y": 1.0, "theta": 0.0}
    assert "sticks out of the area" in refused(tmp_path, data)


def test_zero_length_walls_and_gates_are_refused(tmp_path):
    assert "walls[1]: has zero length" in refused(tmp_path, changed(
        walls=[[4, 0, 4, 1.5], [5, 3, 5, 3]]))
    assert "gates[0]: has zero length" in refused(tmp_path, changed(gates=[[1, 3, 1, 3]]))


def test_an_unknown_kind_or_format_is_refused(tmp_path):
    assert "kind: unknown kind 'maze' (known: slalom, targets, building)" in refused(
        tmp_path, changed(kind="maze"))
    assert "format: must be 1, got 2" in refused(tmp_path, changed(format=2))


def test_missing_and_unknown_fields_are_refused(tmp_path):
    assert "area: missing" in refused(tmp_path, changed(area=None))
    data = changed()
    del data["start"]["pose"]["theta"]
    assert "start.pose.theta: missing" in refused(tmp_path, data)
    message = refused(tmp_path, changed(pin_radus=0.05))
    assert "pin_radus: unknown field" in message


def test_non_finite_numbers_are_refused(tmp_path):
    text = json.dumps(GOOD).replace('"theta": 0.0', '"theta": NaN')
    assert "NaN is not a finite number" in refused(tmp_path, text)
    text = json.dumps(GOOD).replace('"theta": 0.0', '"theta": 1e999')
    assert "start.pose.theta: not a finite number" in refused(tmp_path, text)


def test_wrong_types_bad_json_and_duplicate_fields_are_refused(tmp_path):
    assert "walls[0]: must be [x1, y1, x2, y2]" in refused(tmp_path, changed(walls=[[1, 2]]))
    assert "start.pose.x: must be a number, got a string" in refused(
        tmp_path, json.dumps(GOOD).replace('"x": 0.75', '"x": "0.75"'))
    assert "not valid JSON: line 1" in refused(tmp_path, "{\"format\": 1,")
    assert "field kind appears twice" in refused(
        tmp_path, json.dumps(GOOD).replace('"format": 1', '"kind": "slalom", "format": 1'))


def test_targets_have_pins_and_no_goal(tmp_path):
    targets = json.loads((BUILTIN_DIR / "targets.json").read_text())
    assert "pins: a targets course needs at least one" in refused(
        tmp_path, {**targets, "pins": []})
    assert "goal: not used by a targets course" in refused(
        tmp_path, {**targets, "goal": {"min": [8, 0], "max": [9, 1]}})


def test_overlapping_pins_and_pins_in_walls_are_refused(tmp_path):
    assert "pins[1]: overlaps pins[0]" in refused(tmp_path, changed(pins=[[3, 3], [3.05, 3]]))
    assert "overlaps walls[0]" in refused(tmp_path, changed(pins=[[4.02, 1]]))


def test_a_bad_file_name_is_refused(tmp_path):
    assert "must be lower-case letters" in refused(tmp_path, GOOD, name="Two Rooms")


def test_wall_conflict_definition():
    s = Segment(0, 0, 2, 0)
    assert wall_conflict(s, Segment(2, 0, 3, 0)) is None  # in line, end to end
    assert wall_conflict(s, Segment(2, 0, 2, 1)) is None  # L corner
    assert wall_conflict(s, Segment(1, 0, 1, 1)) is None  # T-junction
    assert wall_conflict(s, Segment(1, 1, 1, 0)) is None  # T-junction, reversed
    assert wall_conflict(s, Segment(3, 0, 4, 0)) is None  # in line, apart
    assert wall_conflict(s, Segment(1, 0, 3, 0)).startswith("overlap")
    assert wall_conflict(s, Segment(0.5, 0, 1.5, 0)).startswith("overlap")  # inside
    assert wall_conflict(s, Segment(1, -1, 1, 1)).startswith("cross")
    assert wall_conflict(s, Segment(1, 1e-7, 1, 1)) is None  # within the tolerance


# The command line ----------------------------------------------------------------------

def test_serve_refuses_an_unknown_course_naming_the_available_ones(tmp_path, capsys):
    assert main(["serve", "--http", "--data-dir", str(tmp_path), "--course", "maze"]) == 2
    assert ("--course 'maze': no such course; available: building, slalom, targets"
            in capsys.readouterr().err)


def test_serve_refuses_a_broken_lab_course(tmp_path, capsys):
    path = write(tmp_path / "courses", "maze", changed(walls=[[0, 2, 2, 2], [1, 2, 3, 2]]))
    assert main(["serve", "--http", "--data-dir", str(tmp_path)]) == 2
    assert f"{path}: walls[1]: walls[0] and walls[1] overlap" in capsys.readouterr().err


def test_numbers_too_large_nesting_too_deep_and_broken_text_are_named_not_crashes(tmp_path):
    big = json.dumps(GOOD).replace('"x": 0.75', '"x": ' + "9" * 400)
    assert "start.pose.x: not a finite number" in refused(tmp_path, big)
    huge = json.dumps(GOOD).replace('"x": 0.75', '"x": ' + "9" * 5000)
    assert "not valid JSON" in refused(tmp_path, huge)
    assert "nested too deeply" in refused(tmp_path, "[" * 100_000 + "]" * 100_000)
    far = changed(area={"min": [-1e308, 0], "max": [1e308, 4]})
    assert "area.min[0]: -1e+308 is beyond 10000" in refused(tmp_path, far)
    surrogate = json.dumps(GOOD).replace('"Two rooms"', '"Two rooms \\ud800"')
    assert "title: not Unicode text" in refused(tmp_path, surrogate)


def test_a_heading_in_degrees_is_refused(tmp_path):
    data = changed()
    data["start"]["pose"]["theta"] = 90
    assert "start.pose.theta: 90 is beyond 2 pi: radians expected" in refused(tmp_path, data)


def test_a_start_pose_touching_the_areas_edge_is_refused(tmp_path):
    data = changed()
    data["start"]["pose"] = {"x": 0.254, "y": 1.0, "theta": 0.0}  # the P3-AT's back on x = 0
    assert "sticks out of the area" in refused(tmp_path, data)


def test_a_gate_inside_the_goal_is_refused(tmp_path):
    data = changed(gates=[[7, 2.5, 7, 4]])  # within the goal [6.5, 8] x [2.5, 4]
    assert "gates[0]: an end is inside the goal" in refused(tmp_path, data)
