"""Formula-safe text cells for every CSV WristPilot writes, and their exact inverse for
every CSV it reads.

A spreadsheet takes a cell beginning with =, +, -, @, a tab or a carriage return for a
formula (OWASP, "CSV Injection"): a participant's note "=HYPERLINK(...)" would run when
the experimenter opens the export. Text cells that begin so are written with a leading
apostrophe, which spreadsheets show as text and hide. Numbers are never prefixed (-0.5
stays a number): only text goes through here.

The rule is exactly invertible, so export -> import gives the text back as entered: a
text is prefixed when, past any apostrophes it begins with, it begins with a formula
character ("'=x" is written "''=x"); reading drops one apostrophe from such a cell.
"""

from __future__ import annotations

FORMULA_STARTS = frozenset("=+-@\t\r")


def _looks_like_formula(text: str) -> bool:
    return text.lstrip("'")[:1] in FORMULA_STARTS


def safe_text(text: str) -> str:
    """The cell to write for a text value."""
    return "'" + text if _looks_like_formula(text) else text


def read_text(cell: str) -> str:
    """The text value of a cell written by safe_text (other cells unchanged)."""
    return cell[1:] if cell[:1] == "'" and _looks_like_formula(cell) else cell
