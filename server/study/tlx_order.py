"""The order of NASA-TLX's pairwise comparisons for one participant.

The standard procedure (Hart & Staveland, 1988; NASA TLX paper-and-pencil manual) shows
the 15 pairs of subscales in a random order, each with its two subscales on random
sides, so that neither the position of a pair nor the side of a subscale biases the
weights. Here the order is drawn from a seed kept per participant (the store keeps the
drawn order too), so the same participant sees the same order on every reload and every
form, and two participants see different ones.

Pure functions; `random.Random(seed)` gives the same draw for a seed on every platform.
"""

from __future__ import annotations

import random
import secrets
from collections.abc import Sequence

from server.study.questionnaires import TLX_PAIRS, QuestionnaireError, pair_key

__all__ = ["SEED_LIMIT", "check_pair_order", "new_seed", "pair_order"]

SEED_LIMIT = 2**31  # seeds fit a 32-bit signed integer column


def new_seed() -> int:
    """A fresh seed for a new participant's order."""
    return secrets.randbelow(SEED_LIMIT)


def pair_order(seed: int) -> list[tuple[str, str]]:
    """The 15 pairs as (left, right), in the order shown: all 15, each once, shuffled by
    `seed`, and each pair's sides swapped by a coin toss of the same generator."""
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TypeError(f"seed: {seed!r} is not an integer")
    rng = random.Random(seed)
    pairs = list(TLX_PAIRS)
    rng.shuffle(pairs)
    return [(second, first) if rng.random() < 0.5 else (first, second)
            for first, second in pairs]


def check_pair_order(order: Sequence[Sequence[str]]) -> list[tuple[str, str]]:
    """A stored order back as (left, right) tuples, refused (QuestionnaireError) unless it
    holds each of the 15 pairs exactly once."""
    out: list[tuple[str, str]] = []
    seen: set[str] = set()
    for item in order:
        if len(item) != 2:
            raise QuestionnaireError("pair_order", f"TLX pair order: {item!r} is not a pair")
        left, right = str(item[0]), str(item[1])
        key = pair_key(left, right)
        if key in seen:
            raise QuestionnaireError("pair_order", f"TLX pair order: {key} appears twice")
        seen.add(key)
        out.append((left, right))
    if len(out) != len(TLX_PAIRS):
        raise QuestionnaireError("pair_order", f"TLX pair order: {len(out)} pairs, "
                                               f"expected {len(TLX_PAIRS)}")
    return out
