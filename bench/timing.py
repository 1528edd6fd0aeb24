"""Timing for bench/: functions timed in turn within each round, so that a
ratio of two of them sees the same state of a noisy shared machine, and
figures as a median with the min-max over rounds."""

from __future__ import annotations

import statistics
import time


def in_turn(fns, rounds: int, calls: int = 1, warmup: int = 1) -> list[list[float]]:
    """Per function, the time of one call in each round: every round times
    ``calls`` calls of each function in turn, after ``warmup`` calls of each."""
    for fn in fns:
        for _ in range(warmup):
            fn()
    times = [[] for _ in fns]
    for _ in range(rounds):
        for fn, record in zip(fns, times):
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            record.append((time.perf_counter() - t0) / calls)
    return times


def median_time(fn, rounds: int, warmup: int = 1) -> float:
    return statistics.median(in_turn([fn], rounds, warmup=warmup)[0])


def spread(values, scale: float = 1.0, digits: int = 1) -> str:
    """``median (min-max)`` of ``values`` times ``scale``."""
    v = [x * scale for x in values]
    return f"{statistics.median(v):.{digits}f} ({min(v):.{digits}f}-{max(v):.{digits}f})"


def per_second(times, amount: float, scale: float = 1e-6, digits: int = 1) -> str:
    """``spread`` of ``amount`` per second (times ``scale``: millions by default)."""
    return spread([amount / t for t in times], scale, digits)


def speedup(fk_times, peer_times, digits: int = 2) -> str:
    """How many times as fast as the peer fk is: the median of the per-round
    ratios peer/fk, with their min-max, e.g. ``2.10x (1.80-2.40)``."""
    ratios = [p / f for f, p in zip(fk_times, peer_times)]
    return f"{statistics.median(ratios):.{digits}f}x ({min(ratios):.{digits}f}-{max(ratios):.{digits}f})"

