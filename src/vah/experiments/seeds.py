"""Seeds: one per (N, category, repetition, attempt), derived from the base seed.

``SeedSequence(base, spawn_key=(N, category code, repetition, attempt))`` is a
pure function of its inputs, so a repetition's seed does not depend on the
order, the number of workers or the machine that runs it: any run can be
re-run alone (``vah run --seed S``) and gives the same result. The category
code is fixed (not the position on the command line) for the same reason.
"""

from __future__ import annotations

import numpy as np

from vah.errors import ConfigError

#: Stable codes of the claim categories (never renumber: seeds depend on them).
CATEGORY_CODES: dict[str, int] = {"low": 1, "high": 2, "mixed": 3, "kill": 4}


def repetition_seed(base: int, robots: int, category: str, rep: int, attempt: int = 0) -> int:
    """The RunConfig seed of one draw attempt of one repetition (a 63-bit integer)."""
    try:
        code = CATEGORY_CODES[category]
    except KeyError:
        raise ConfigError(f"category {category!r} has no seed code") from None
    ss = np.random.SeedSequence(base, spawn_key=(robots, code, rep, attempt))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
