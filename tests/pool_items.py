"""Item functions for the tests of the process pools: this module imports
only the standard library, so a spawned worker starts without loading
Drake, and a test's timeouts measure the pool, not an import."""

import os
import time


def square_or_hang(x):
    """Hangs (for an hour) on 3, fails on 4, squares the rest."""
    if x == 3:
        time.sleep(3600)
    if x == 4:
        raise RuntimeError("bad sample")
    return x * x


def pid(_):
    return os.getpid()


_LOADED = []


def _load_slowly():
    if not _LOADED:  # once per process, as a module's import is
        time.sleep(2.0)
        _LOADED.append(True)
    return SlowToLoad()


class SlowToLoad:
    """An item function whose first unpickling in a worker takes 2 s, as
    a heavy import does."""

    def __reduce__(self):
        return _load_slowly, ()

    def __call__(self, x):
        return x


def record_sample(args):
    """A Monte Carlo sample function: (|first lean|, seed is odd)."""
    plant, leans, seed, key = args
    return float(abs(leans[0])), bool(seed % 2)


def slow_record_sample(args):
    time.sleep(0.3)
    return record_sample(args)


def slow_square(x):
    time.sleep(0.3)
    return x * x
