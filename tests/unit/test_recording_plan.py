"""The prompt schedule of a recording: rounds of every gesture, shuffled per round."""

from __future__ import annotations

from server.training.recording_session import RecordingPlan, RecordingSession


def test_every_round_prompts_every_gesture_once_in_a_varying_order():
    plan = RecordingPlan(("up", "down", "left", "right", "circle"), repetitions=12, seed=3)
    order = plan.schedule()
    assert len(order) == 60
    rounds = [order[i: i + 5] for i in range(0, 60, 5)]
    assert all(sorted(r) == sorted(plan.gestures) for r in rounds)
    assert len({tuple(r) for r in rounds}) > 1
    assert order == RecordingPlan(plan.gestures, 12, seed=3).schedule()


def test_progress_counts_prompts_given():
    session = RecordingSession(7, RecordingPlan(("up", "down"), repetitions=3))
    assert session.progress() == {"recording": 7, "state": "running", "done": 0, "total": 6,
                                  "gesture": None, "participant": None}
    session.prompts.append(["down", 1200.0])
    assert session.progress()["done"] == 1 and session.progress()["gesture"] == "down"
    assert session.proposals() == []  # nothing streamed yet
