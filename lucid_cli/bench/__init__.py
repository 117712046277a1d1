"""`lucid bench ...`: throughput figures measured in one run, printed as ratios."""

import time


def rate(fn, n: int, warmup: int = 2) -> float:
    """Calls per second of fn over n timed calls, after warmup untimed ones."""
    for _ in range(warmup):
        fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - t0)
