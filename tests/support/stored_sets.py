"""Rewriting a stored template set in a test server's SQLite database, as another
version of the server, or a hand edit, would have left it."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Callable


def rewrite_stored_set(data_dir, set_id: int, edit: Callable[[dict], None]) -> None:
    """Applies edit to each of the set's stored templates (Template.to_json dicts)."""
    with sqlite3.connect(data_dir / "wristpilot.db") as db:
        (text,) = db.execute("SELECT templates FROM template_sets WHERE id = ?",
                             (set_id,)).fetchone()
        templates = json.loads(text)
        for template in templates:
            edit(template)
        db.execute("UPDATE template_sets SET templates = ? WHERE id = ?",
                   (json.dumps(templates), set_id))
