"""numba kernels compiled on first use: :func:`lazy` wraps a plain-Python loop function.

numba is imported (and a kernel compiled, or loaded from its on-disk cache) only when a kernel
first runs, so commands that never need one (info, convert) start without it. ``AVAILABLE`` is
False when numba is not installed; callers then keep to their numpy paths.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from typing import Any

AVAILABLE = importlib.util.find_spec("numba") is not None


class lazy:  # a decorator, lower-case like numba's own
    """``fn`` compiled with ``numba.njit(cache=True, nogil=True)`` on the first call."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn
        self._compiled: Any = None

    def compiled(self) -> Any:
        """The compiled kernel (compiling or loading it now if needed)."""
        if self._compiled is None:
            import numba

            self._compiled = numba.njit(cache=True, nogil=True)(self.fn)
        return self._compiled

    def __call__(self, *args: Any) -> Any:
        return self.compiled()(*args)
