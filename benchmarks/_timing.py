"""Timing shared by the benchmark scripts."""

from __future__ import annotations

import time


def best_time(fn, repeat: int) -> tuple[float, object]:
    """The shortest wall time (s) of ``repeat`` calls of ``fn`` and the last call's result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out
