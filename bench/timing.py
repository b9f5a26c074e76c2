"""The benchmarks' timing loops: one place, so every figure is taken the same way."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

T = TypeVar("T")


def rate(fn: Callable[[], object], seconds: float) -> float:
    """Calls per second of ``fn`` over about ``seconds`` (after one warm-up call)."""
    fn()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        calls += 1
    return calls / (time.perf_counter() - start)


def times_ms(fn: Callable[[T], object], inputs: Sequence[T]) -> dict[str, float]:
    """``fn`` called once on each of ``inputs``, in order: median and longest wall time, and the
    median CPU time of this process (ms): on a loaded machine the wall time is this process's
    share of the cores; the CPU time is what an idle one would take (work in another process
    is not in it)."""
    wall, cpu = [], []
    for item in inputs:
        start, start_cpu = time.perf_counter(), time.process_time()
        fn(item)
        wall.append(1000.0 * (time.perf_counter() - start))
        cpu.append(1000.0 * (time.process_time() - start_cpu))
    return {
        "median_ms": statistics.median(wall),
        "max_ms": max(wall),
        "cpu_median_ms": statistics.median(cpu),
    }
