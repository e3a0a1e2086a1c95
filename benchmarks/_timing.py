"""Timing helper shared by the benchmark scripts (run from this folder's parent)."""

import time

import numpy as np


def timed(function, repeat: int = 3) -> float:
    """Best wall time of ``repeat`` calls of ``function``, s."""
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best
