"""The starter templates shipped with the package, and how to regenerate them.

They are SYNTHETIC: built from epochs of the physical wrist model in synthetic.py,
because no watch recordings existed when WristPilot started. They get a newcomer
driving; templates recorded from the operator's own gestures replace them.

Regenerate with `python -m server.recognition.starters` (deterministic).
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

from server.recognition.template import Template

STARTER_PATH = Path(__file__).with_name("starter_templates.json")
RATE_HZ = 50.0
NOTE = ("Synthetic starter templates from the wrist model of server/recognition/synthetic.py; "
        "replace them with recordings of the operator.")


def generate() -> dict:
    # Here, not at import: the wrist model needs scipy (seconds to load), and a server
    # only loads the shipped file.
    from server.recognition.synthetic import starter_templates

    return {
        "note": NOTE,
        "rate_hz": RATE_HZ,
        "hands": {hand: [t.to_json() for t in starter_templates(RATE_HZ, hand)]
                  for hand in ("right", "left")},
    }


@cache
def load_starters(hand: str = "right") -> tuple[Template, ...]:
    payload = json.loads(STARTER_PATH.read_text())
    if hand not in payload["hands"]:
        raise ValueError(f"hand: no starter templates for {hand!r}")
    return tuple(Template.from_json(item) for item in payload["hands"][hand])


if __name__ == "__main__":
    STARTER_PATH.write_text(json.dumps(generate(), indent=None, separators=(",", ":")) + "\n")
    print(f"wrote {STARTER_PATH}")
