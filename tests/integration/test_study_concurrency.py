"""Concurrent writes to one study on both database backends (SQLite and a real
PostgreSQL server): participants added at the same moment all get in, each with its own
number; none is refused with a conflict that a retry was meant to absorb."""

from __future__ import annotations

import threading

WRITERS = 20


def at_once(count: int, call) -> list:  # noqa: ANN001
    barrier = threading.Barrier(count)
    outcomes: list = [None] * count

    def run(index: int) -> None:
        barrier.wait()
        try:
            outcomes[index] = call()
        except Exception as exc:  # noqa: BLE001 - the outcome under test
            outcomes[index] = exc

    threads = [threading.Thread(target=run, args=(i,)) for i in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(120)
    return outcomes


def test_twenty_participants_added_at_once_all_get_in(store):
    study = store.create_study("Crowd", ["smartwatch", "remote"], ["slalom", "targets"])
    for _ in range(3):
        outcomes = at_once(WRITERS, lambda: store.add_participant(study["id"]))
        assert [o for o in outcomes if isinstance(o, Exception)] == []
    participants = store.list_participants(study["id"])
    assert len(participants) == 3 * WRITERS
    assert sorted(p["number"] for p in participants) == list(range(1, 3 * WRITERS + 1))
    assert len({p["code"] for p in participants}) == 3 * WRITERS
    assert all(p["trials"]["planned"] == 4 for p in participants)
