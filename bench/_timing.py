"""Timing helper shared by the benchmarks."""

import time


def best_of(function, repeats: int) -> float:
    """The shortest wall time of ``repeats`` calls of ``function`` (s): the least disturbed."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
