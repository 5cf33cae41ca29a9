"""Epoch proposals: each prompted repetition's motion is found in its slot."""

from __future__ import annotations

import numpy as np

from server.recognition.epochs import propose_epochs
from server.recognition.synthetic import GESTURES, gesture_duration, synth_stream


def test_each_prompted_gesture_is_bracketed_by_its_proposal():
    rng = np.random.default_rng(0)
    prompts, gestures = [], []
    for i in range(10):
        name = GESTURES[i % 5]
        at = 1.0 + 2.5 * i
        reaction = rng.uniform(0.3, 0.8)  # the operator reacts to the prompt
        prompts.append((name, at * 1000.0))
        gestures.append((name, at + reaction))
    stream = synth_stream(1.0 + 2.5 * 10, "rest", gestures=gestures, rng=rng, vary=False)
    times = np.arange(len(stream)) * 20.0
    proposals = propose_epochs(times, stream, prompts)
    assert [p.gesture for p in proposals] == [name for name, _ in prompts]
    for proposal, (name, start) in zip(proposals, gestures, strict=True):
        assert proposal.found
        true_start, true_end = start * 1000.0, (start + gesture_duration(name)) * 1000.0
        assert proposal.start_ms <= true_start + 60.0
        assert proposal.end_ms >= true_end - 120.0
        # Tight: no more than a margin and a little smoothing beyond the motion.
        assert proposal.end_ms - proposal.start_ms <= (true_end - true_start) + 500.0


def test_a_slot_without_motion_is_proposed_whole_and_marked_not_found():
    stream = synth_stream(6.0, "rest", rng=np.random.default_rng(1))
    times = np.arange(len(stream)) * 20.0
    proposals = propose_epochs(times, stream, [("up", 1000.0), ("down", 3500.0)])
    assert [p.found for p in proposals] == [False, False]
    assert proposals[0].start_ms == 1000.0 and proposals[0].end_ms == 3500.0


def test_proposals_hold_over_tilting_and_walking():
    for kind in ("tilting", "walking"):
        rng = np.random.default_rng(0)
        prompts, gestures = [], []
        for i in range(20):
            name, at = GESTURES[i % 5], 1.0 + 2.5 * i
            prompts.append((name, at * 1000.0))
            gestures.append((name, at + rng.uniform(0.3, 0.8)))
        stream = synth_stream(1.0 + 2.5 * 20, kind, gestures=gestures, rng=rng)
        proposals = propose_epochs(np.arange(len(stream)) * 20.0, stream, prompts)
        for proposal, (name, start) in zip(proposals, gestures, strict=True):
            true_start, true_end = start * 1000.0, (start + gesture_duration(name)) * 1000.0
            assert proposal.found, (kind, proposal)
            assert proposal.start_ms <= true_start + 100.0, (kind, proposal, true_start)
            assert proposal.end_ms >= true_end - 200.0, (kind, proposal, true_end)
            assert proposal.end_ms - proposal.start_ms <= (true_end - true_start) + 800.0


def test_a_prompt_after_the_last_sample_gets_an_empty_slot_never_a_reversed_one():
    stream = synth_stream(3.0, "rest", rng=np.random.default_rng(4))
    times = np.arange(len(stream)) * 20.0
    proposals = propose_epochs(times, stream, [("up", 500.0), ("down", times[-1] + 300.0)])
    last = proposals[-1]
    assert last.start_ms <= last.end_ms and not last.found
