"""Draws docs/images/architecture.png: WristPilot's data flow, one box per folder of
server/ (docs/architecture.md shows it). Needs matplotlib, which the server does not:
`pip install matplotlib` into any venv, then `python scripts/architecture_png.py`.
Run it again when the layout of server/ changes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "images" / "architecture.png"

FLOW = "#dbeafe"  # the per-sample flow, watch to robot
BESIDE = "#e5e7eb"  # folders beside the flow that keep its data
CORE = "#fde68a"  # app.py, which composes them
EDGE = "#f3f4f6"  # outside the server: devices and robots

# name: (x, y, width, height, colour, label); units are the figure's data coordinates.
BOXES = {
    "watch": (0.2, 6.0, 2.6, 1.4, EDGE, "watch page\nserver/watch_app\nwss /ws/watch"),
    "console": (0.2, 4.1, 2.6, 1.4, EDGE, "console\nserver/web\nhttps /api\nwss /ws/console"),
    "api": (3.6, 4.1, 2.2, 3.3, FLOW, "api/\nrouters and\nsockets only"),
    "app": (3.6, 1.9, 2.2, 1.5, CORE, "app.py\nWristPilot:\ncomposes all"),
    "sensing": (6.8, 6.0, 2.5, 1.4, FLOW, "sensing/\nattitude, clock,\nresampling"),
    "recognition": (10.1, 6.0, 2.5, 1.4, FLOW, "recognition/\ntemplates,\nspotters"),
    "control": (13.4, 6.0, 2.5, 1.4, FLOW, "control/\nmodes, mapping,\nsafety, rig loop"),
    "robots": (16.7, 6.0, 2.5, 1.4, FLOW, "robots/\nsim, p2os,\nrosbridge"),
    "robot": (19.9, 6.0, 2.0, 1.4, EDGE, "robot,\nMobileSim\nor ROS"),
    "db": (8.4, 0.0, 2.6, 1.3, BESIDE, "db/\nengine, models,\nmigrations, accounts"),
    "training": (10.1, 2.3, 2.5, 1.4, BESIDE, "training/\nrecordings,\ntemplate sets"),
    "study": (13.4, 2.3, 2.5, 1.4, BESIDE, "study/\ntrials, telemetry,\nstatistics, CSV"),
    "sim": (16.7, 2.3, 2.5, 1.4, BESIDE, "sim/\nworld, courses,\nscoring"),
}

# (from, to, label, style[, connection]): solid = data flow, dashed = uses / keeps data in.
ARROWS = [
    ("watch", "api", "", "-"),
    ("console", "api", "", "-"),
    ("api", "sensing", "samples", "-"),
    ("sensing", "recognition", "stream", "-"),
    ("recognition", "control", "gestures", "-"),
    ("control", "robots", "(v, omega)", "-"),
    ("robots", "robot", "", "-"),
    ("api", "app", "", "--"),
    ("app", "training", "", "--"),
    ("app", "study", "", "--", "arc3,rad=0.35"),
    ("app", "db", "", "--"),
    ("training", "db", "", "--"),
    ("study", "db", "", "--"),
    ("training", "recognition", "template sets", "--"),
    ("study", "control", "follows a rig", "--"),
    ("robots", "sim", "sim driver", "--"),
    ("study", "sim", "", "--"),
]


def centre(name: str) -> tuple[float, float]:
    x, y, w, h, *_ = BOXES[name]
    return x + w / 2, y + h / 2


def anchor(name: str, towards: str) -> tuple[float, float]:
    """The point on the edge of box `name` facing box `towards`."""
    x, y, w, h, *_ = BOXES[name]
    cx, cy = centre(name)
    tx, ty = centre(towards)
    dx, dy = tx - cx, ty - cy
    if dx == 0 and dy == 0:
        return cx, cy
    scale = min((w / 2) / abs(dx) if dx else float("inf"),
                (h / 2) / abs(dy) if dy else float("inf"))
    return cx + dx * scale, cy + dy * scale


def main() -> None:
    fig, ax = plt.subplots(figsize=(18, 7.6), dpi=100)
    ax.set_xlim(0, 22.2)
    ax.set_ylim(-0.6, 8.6)
    ax.axis("off")
    ax.text(11.1, 8.35, "WristPilot: the data flow, one box per folder of server/",
            ha="center", va="center", fontsize=15, weight="bold")
    # The rig: the four stages one sample goes through.
    ax.add_patch(FancyBboxPatch((6.6, 5.8), 12.8, 1.8, boxstyle="round,pad=0.05",
                                fc="none", ec="#2563eb", ls=":", lw=1.5))
    ax.text(13.0, 7.8, "a rig, per sample and per 50 Hz control tick", ha="center",
            fontsize=10, color="#2563eb")
    for x, y, w, h, colour, label in BOXES.values():
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.06", fc=colour,
                                    ec="#374151", lw=1.2))
        ax.text(x + w / 2, y + h / 2, label, ha="center", va="center", fontsize=10)
    for start, end, label, style, *curve in ARROWS:
        a, b = anchor(start, end), anchor(end, start)
        ax.add_patch(FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=16, lw=1.4,
                                     ls=style, color="#111827" if style == "-" else "#6b7280",
                                     shrinkA=4, shrinkB=4,
                                     connectionstyle=curve[0] if curve else "arc3"))
        if label:
            ax.text((a[0] + b[0]) / 2, (a[1] + b[1]) / 2 + 0.12, label, ha="center",
                    va="bottom", fontsize=9, color="#1f2937",
                    bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 1})
    legend = [(FLOW, "the per-sample flow"), (BESIDE, "beside the flow: keeps its data"),
              (CORE, "composes the folders"), (EDGE, "outside the server")]
    for i, (colour, text) in enumerate(legend):
        ax.add_patch(FancyBboxPatch((0.25, 0.0 + 0.5 * i), 0.35, 0.3,
                                    boxstyle="round,pad=0.02", fc=colour, ec="#374151"))
        ax.text(0.75, 0.15 + 0.5 * i, text, va="center", fontsize=9)
    ax.text(15.0, 0.4, "solid: data flow; dashed: uses, or keeps its data in",
            ha="center", fontsize=9, color="#4b5563")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, bbox_inches="tight", facecolor="white")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
