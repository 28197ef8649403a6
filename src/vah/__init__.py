"""vah: Verify-Adapt-Hold for manipulated claims in multi-robot fleets."""

import gc

__version__ = "0.1.0"

# Cyclic GC thresholds of vah's own processes (the CLI's, the sweep pool's workers).
GC_THRESHOLDS = (100_000, 50, 100)


def tune_gc() -> None:
    """Run Python's cyclic garbage collector about 100 times less often than its default
    (700 allocations): a run allocates millions of short-lived tuples and lists and makes
    almost no cycles, and the default passes were about a fifth of a 100-robot VAH run's
    CPU time (timed with ``gc.callbacks``). Reference counting still frees everything
    else at once; a library user's process keeps its own settings unless it calls this."""
    gc.set_threshold(*GC_THRESHOLDS)
