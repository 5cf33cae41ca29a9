"""Pictures of a quality report, as standalone SVG text (no I/O, no dependencies).

confusion_svg draws a confusion matrix: true gestures down, recognised ones across,
each cell shaded by its share of its row (green on the diagonal, red off it) with its
count written in; the row total and, when the method can reject, the rejected count at
the right; a title above. The text is escaped, so labels are safe to draw as they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import escape

CELL = 44
FONT = "font-family='system-ui, -apple-system, Segoe UI, sans-serif'"


def _attr(text: str) -> str:
    return escape(str(text), {'"': "&quot;", "'": "&apos;"})


def confusion_svg(labels: Sequence[str], confusion: Sequence[Sequence[int]], title: str,
                  rejected: Sequence[int] | None = None, subtitle: str = "") -> str:
    """The matrix as an SVG document (UTF-8 text)."""
    n = len(labels)
    if len(confusion) != n or any(len(row) != n for row in confusion):
        raise ValueError(f"confusion must be {n} x {n} for {n} labels")
    if rejected is not None and len(rejected) != n:
        raise ValueError(f"rejected must have {n} counts")
    label_width = max(60, 8 * max((len(str(x)) for x in labels), default=1) + 16)
    left, top = label_width + 24, 100
    extra = 2 if rejected is not None and any(rejected) else 1
    # Wide enough for the title and subtitle too (about 9 and 7 px a character).
    width = max(left + CELL * (n + extra) + 16, 32 + 9 * len(title), 32 + 7 * len(subtitle))
    height = top + CELL * n + 40
    parts = [
        f"<svg xmlns='http://www.w3.org/2000/svg' width='{width}' height='{height}' "
        f"viewBox='0 0 {width} {height}' role='img' aria-label='{_attr(title)}'>",
        f"<rect width='{width}' height='{height}' fill='#ffffff'/>",
        f"<text x='16' y='26' {FONT} font-size='16' font-weight='600' fill='#0f172a'>"
        f"{escape(title)}</text>",
    ]
    if subtitle:
        parts.append(f"<text x='16' y='46' {FONT} font-size='12' fill='#475569'>"
                     f"{escape(subtitle)}</text>")
    parts.append(f"<text x='{left + CELL * n / 2}' y='{top - 30}' {FONT} font-size='11' "
                 f"fill='#475569' text-anchor='middle'>recognised as</text>")
    parts.append(f"<text x='{left - 8}' y='{top - 10}' {FONT} font-size='11' "
                 f"fill='#475569' text-anchor='end'>true</text>")
    for j, label in enumerate(labels):
        parts.append(f"<text x='{left + CELL * j + CELL / 2}' y='{top - 10}' {FONT} "
                     f"font-size='12' fill='#0f172a' text-anchor='middle'>"
                     f"{escape(str(label))}</text>")
    parts.append(f"<text x='{left + CELL * n + CELL / 2}' y='{top - 10}' {FONT} font-size='11' "
                 f"fill='#475569' text-anchor='middle'>total</text>")
    if extra == 2:
        parts.append(f"<text x='{left + CELL * (n + 1) + CELL / 2}' y='{top - 10}' {FONT} "
                     f"font-size='11' fill='#475569' text-anchor='middle'>rejected</text>")
    for i, label in enumerate(labels):
        y = top + CELL * i
        row = [int(v) for v in confusion[i]]
        total = sum(row) + (int(rejected[i]) if rejected is not None else 0)
        parts.append(f"<text x='{left - 8}' y='{y + CELL / 2 + 4}' {FONT} font-size='12' "
                     f"fill='#0f172a' text-anchor='end'>{escape(str(label))}</text>")
        for j, count in enumerate(row):
            share = count / total if total else 0.0
            colour = "34,197,94" if i == j else "239,68,68"
            alpha = 0.12 + 0.88 * share if count else 0.0
            x = left + CELL * j
            parts.append(f"<rect x='{x}' y='{y}' width='{CELL}' height='{CELL}' "
                         f"fill='rgb({colour})' fill-opacity='{alpha:.2f}' stroke='#cbd5e1'>"
                         f"<title>{_attr(label)} as {_attr(labels[j])}: {count}</title></rect>")
            parts.append(f"<text x='{x + CELL / 2}' y='{y + CELL / 2 + 4}' {FONT} font-size='13' "
                         f"fill='#0f172a' text-anchor='middle'>{count}</text>")
        parts.append(f"<text x='{left + CELL * n + CELL / 2}' y='{y + CELL / 2 + 4}' {FONT} "
                     f"font-size='12' fill='#475569' text-anchor='middle'>{total}</text>")
        if extra == 2 and rejected is not None:  # extra == 2 only when rejected is given
            parts.append(f"<text x='{left + CELL * (n + 1) + CELL / 2}' y='{y + CELL / 2 + 4}' "
                         f"{FONT} font-size='12' fill='#b45309' text-anchor='middle'>"
                         f"{int(rejected[i])}</text>")
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
