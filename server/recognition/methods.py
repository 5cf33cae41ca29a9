"""The recognition methods a template set can use, side by side: building a set from
accepted epochs (templates and quality report) and making the streaming recognizer a
rig runs with it.

- `paper`: the original method (quality.build_template_set, spotter.Spotter): one
  aligned-average template per gesture, correlation threshold, margin, energy gate.
- `verified`: several templates per gesture propose candidates, banded DTW against the
  gesture's epochs confirms them (verified.py).
- `segmented`: a motion segmenter cuts the stream, and each closed segment is named
  once, or rejected, off the control loop (segmented.py).

A set built with `verified` carries the original method's figures beside its own: the
original is the baseline every report compares with. The method travels with the
templates (their meta names it, and the template set's `method` column), so that
make_spotter() needs nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from server.recognition import dtw
from server.recognition.quality import build_template_set
from server.recognition.replay import Stream, replay
from server.recognition.segmented import METHOD as SEGMENTED
from server.recognition.segmented import SegmentedRecognizer, SegmentModel, build_segmented
from server.recognition.spotter import Spotter, SpotterSettings
from server.recognition.template import Template
from server.recognition.verified import METHOD as VERIFIED
from server.recognition.verified import RADIUS, VerifiedModel, VerifiedSpotter, build_verified

PAPER = "paper"
METHODS = (PAPER, VERIFIED, SEGMENTED)


class Recognizer(Protocol):
    """What the rig and the benchmarks push samples into."""

    def push(self, sample: Sequence[float], t: float): ...  # -> GestureEvent | None

    def reset(self) -> None: ...


@dataclass
class TemplateSetLike:
    """A method and its templates (what a stored template set holds)."""

    method: str
    templates: list[Template]


def check_method(method: str) -> str:
    if method not in METHODS:
        raise ValueError(f"method {method!r}: known methods are {', '.join(METHODS)}")
    return method


def method_of(templates: Sequence[Template]) -> str:
    """The method a list of templates was built for, from their meta (paper when it
    says nothing: the original method's templates and the starters)."""
    named = {str(t.meta.get("method", PAPER)) for t in templates}
    if len(named) > 1:
        raise ValueError(f"templates of several methods in one set: {sorted(named)}")
    return check_method(named.pop() if named else PAPER)


def with_method(templates: Sequence[Template], method: str) -> list[Template]:
    """The templates, each marked with the method (as make_spotter reads it)."""
    check_method(method)
    for t in templates:
        if method == PAPER:
            t.meta.pop("method", None)
        else:
            t.meta["method"] = method
    return list(templates)


def make_spotter(template_set: TemplateSetLike | Sequence[Template], rate_hz: float,
                 settings: SpotterSettings | None = None) -> Recognizer:
    """The streaming recognizer of a template set (or a plain list of templates, whose
    meta names the method)."""
    if isinstance(template_set, TemplateSetLike):
        method, templates = check_method(template_set.method), list(template_set.templates)
    else:
        templates = list(template_set)
        method = method_of(templates)
    if method == VERIFIED:
        return VerifiedSpotter(VerifiedModel.from_templates(templates), rate_hz, settings)
    if method == SEGMENTED:
        return SegmentedRecognizer(SegmentModel.from_templates(templates), rate_hz)
    return Spotter(templates, rate_hz, settings)


def ready_set(stored: Sequence[dict], method: str) -> list[Template]:
    """A stored set's templates (Template.to_json), marked with its method, checked by
    making a spotter of them: a ValueError says why this version cannot recognise with
    them (a set stored by another version, or edited by hand). Call it off the event
    loop: the first spotter of a verified set fits its second opinion (up to a second,
    once per process), so the rig's own spotters are then quick to make."""
    try:
        templates = with_method([Template.from_json(t) for t in stored], check_method(method))
        if not templates:
            raise ValueError("no templates")
        make_spotter(templates, templates[0].rate_hz)
    except (KeyError, TypeError, IndexError, AttributeError) as exc:
        raise ValueError(f"unreadable templates ({type(exc).__name__}: {exc})") from None
    return templates


# Building --------------------------------------------------------------------------------


def _method_figures(labels: list[str], confusion: np.ndarray, rejected: list[int]) -> dict:
    total = int(confusion.sum()) + sum(rejected)
    return {"labels": labels, "confusion": confusion.tolist(), "rejected": rejected,
            "loo_accuracy": float(np.trace(confusion) / total) if total else 0.0}


def verified_loo(model: VerifiedModel) -> dict:
    """Leave-one-out figures of the verified decision on each epoch's own span: the
    gesture of its nearest other epoch (banded DTW) is declared when within that
    gesture's limit and the second opinion, fitted without the epoch, names it too;
    rejected otherwise. (The limits and the clusters were set with every epoch.)"""
    labels = [g.name for g in model.gestures]
    exemplars = np.concatenate([g.exemplars for g in model.gestures])
    owner = np.concatenate([np.full(len(g.exemplars), i) for i, g in enumerate(model.gestures)])
    pair = dtw.pairwise(exemplars, RADIUS)
    np.fill_diagonal(pair, np.inf)
    opinions = model.left_out_opinions()
    confusion = np.zeros((len(labels), len(labels)), dtype=int)
    rejected = [0] * len(labels)
    for i, row in enumerate(pair):
        nearest = int(np.argmin(row))
        got = int(owner[nearest])
        if row[nearest] > model.gestures[got].limit or (
                opinions is not None and opinions[i] != labels[got]):
            rejected[int(owner[i])] += 1
        else:
            confusion[int(owner[i]), got] += 1
    return _method_figures(labels, confusion, rejected)


def build_set(method: str, epochs: dict[str, list[np.ndarray]], rate_hz: float,
              null_stretches: list[np.ndarray] | None = None,
              streams: list[Stream] | None = None,
              every_epoch: list[Stream] | None = None) -> tuple[list[Template], dict]:
    """(templates ready to store, quality report) of a template set built with method.

    The report's top level has the set's own method's figures (labels, confusion,
    loo_accuracy, gestures) and "methods": {method: figures} for every method compared,
    the original first. With streams (the recordings: times in s, raw samples, the
    labelled epochs), each method's figures include "replay": the recordings run
    through its recognizer (replay.py); optimistic, the epochs being its own.
    every_epoch: the same recordings with all their epochs, rejected ones too, for the
    verified method's non-gesture shapes (default: streams).
    """
    check_method(method)
    templates, report = build_template_set(epochs, rate_hz, null_stretches)
    templates = with_method(templates, PAPER)
    paper_figures = _method_figures(report["labels"], np.array(report["confusion"]),
                                    [0] * len(report["labels"]))
    report["methods"] = {PAPER: paper_figures}
    if streams:
        paper_figures["replay"] = replay(lambda: make_spotter(templates, rate_hz), streams,
                                         rate_hz)
    if method == PAPER:
        return templates, report
    if method == SEGMENTED:
        return _build_segmented_set(epochs, rate_hz, null_stretches, streams, report)
    # Candidates near a rejected epoch are no evidence of non-gesture motion either.
    rejected = None if every_epoch is None or not streams else [
        [e for e in every if e not in accepted]
        for (_, _, accepted), (_, _, every) in zip(streams, every_epoch, strict=True)]
    model, details = build_verified(epochs, rate_hz, null_stretches, streams, rejected)
    verified_templates = with_method(model.to_templates(), VERIFIED)
    # The stored set's own model: what the rig will load, and its second opinion fitted
    # here is the one the replay and the rig then find ready.
    figures = verified_loo(VerifiedModel.from_templates(verified_templates))
    report.update({
        "method": VERIFIED, "baseline": PAPER,
        "labels": figures["labels"], "confusion": figures["confusion"],
        "loo_accuracy": figures["loo_accuracy"], "rejected": figures["rejected"],
        "verified": details,
    })
    report["methods"][VERIFIED] = figures
    if streams:
        figures["replay"] = replay(lambda: make_spotter(verified_templates, rate_hz), streams,
                                   rate_hz)
    return verified_templates, report


def _build_segmented_set(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                         null_stretches: list[np.ndarray] | None, streams: list[Stream] | None,
                         report: dict) -> tuple[list[Template], dict]:
    model, details = build_segmented(epochs, rate_hz, null_stretches, streams)
    templates = with_method(model.to_templates(), SEGMENTED)
    # Leave-one-out over the training segments (a performance and its partial left out
    # together): named, confused, or rejected.
    figures = _method_figures(details["labels"], np.array(details["confusion"]),
                              details["rejected"])
    figures["loo_false"] = details["loo_false"]
    report.update({"method": SEGMENTED, "baseline": PAPER, "segmented": details,
                   "labels": figures["labels"], "confusion": figures["confusion"],
                   "loo_accuracy": figures["loo_accuracy"], "rejected": figures["rejected"]})
    report["methods"][SEGMENTED] = figures
    if streams:
        figures["replay"] = replay(lambda: _replaying(templates, rate_hz), streams, rate_hz)
    return templates, report


def _replaying(templates: list[Template], rate_hz: float) -> Recognizer:
    """A segmented recognizer that decides each segment before the next sample, so that
    a replay faster than real time scores what the rig would declare."""
    recognizer = SegmentedRecognizer(SegmentModel.from_templates(templates), rate_hz)

    class Waiting:
        def push(self, sample: Sequence[float], t: float):  # noqa: ANN202
            event = recognizer.push(sample, t)
            recognizer.wait_idle()
            return event

        def reset(self) -> None:
            recognizer.reset()

    return Waiting()


def build_recognizer(method: str, epochs: dict[str, list[np.ndarray]], rate_hz: float,
                     null_stretches: list[np.ndarray] | None = None,
                     streams: list[Stream] | None = None) -> TemplateSetLike:
    """A template set of method from epochs, without the quality report."""
    if check_method(method) == VERIFIED:
        verified, _ = build_verified(epochs, rate_hz, null_stretches, streams)
        return TemplateSetLike(VERIFIED, with_method(verified.to_templates(), VERIFIED))
    if method == SEGMENTED:
        segmented, _ = build_segmented(epochs, rate_hz, null_stretches, streams)
        return TemplateSetLike(SEGMENTED, with_method(segmented.to_templates(), SEGMENTED))
    templates, _ = build_template_set(epochs, rate_hz, null_stretches, loo=False)
    return TemplateSetLike(PAPER, with_method(templates, PAPER))
