"""Shared timing helper of the benchmark scripts."""

import statistics
import time


def median_time(function, repeats):
    """(median wall time of ``repeats`` calls [s], the last result)."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result
