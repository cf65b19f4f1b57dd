"""What the benchmarks share: the machine line their results start with, and a median timer.

Benchmarks run as scripts (``python benchmarks/NAME.py``), so this folder is on ``sys.path``
and they import this module as ``_common``.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable


def machine_line(numpy: bool = False) -> str:
    """``machine: x86_64 cores=2 python 3.11.7`` (with the processor and numpy versions when
    ``numpy``): the first line of every benchmark's output."""
    if not numpy:
        return f"machine: {platform.machine()} cores={os.cpu_count()} python " \
               f"{platform.python_version()}"
    import numpy as np

    return (f"machine: {platform.machine()} {platform.processor() or ''} cores={os.cpu_count()} "
            f"python {platform.python_version()} numpy {np.__version__}")


def median_time(fn: Callable[[], object], repeat: int = 3) -> float:
    """Median wall time of ``repeat`` calls of ``fn``, seconds."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
