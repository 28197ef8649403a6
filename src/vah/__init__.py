"""vah: Verify-Adapt-Hold for manipulated claims in multi-robot fleets."""

import gc

__version__ = "0.1.0"

# Cyclic GC thresholds of vah's own processes (the CLI's, the sweep pool's workers).
GC_THRESHOLDS = (1_000_000, 50, 100)


def tune_gc() -> None:
    """Run Python's cyclic garbage collector only after a million more tracked objects
    than it last saw (the default: 700): a run allocates millions of short-lived tuples
    and lists and makes almost no cycles. The default passes were about a fifth of a
    100-robot VAH run's CPU time; at 100 000 the 1000-robot run still made 8 passes of
    0.6 s in all (over the large initial record), at a million none, with the same peak
    memory (timed with ``gc.callbacks``). Reference counting still frees everything
    else at once; a library user's process keeps its own settings unless it calls this."""
    gc.set_threshold(*GC_THRESHOLDS)
