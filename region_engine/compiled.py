"""numba's njit for the few-point kernels, with its disk cache where a cache directory is
writable (NUMBA_CACHE_DIR, the sources' __pycache__, ~/.cache/numba), else compiled once per
process: a read-only install must not fail to import. Only the kernel modules import this
(numba and LLVM cost about 0.3 s and 65 MB), and they are imported on first use.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import njit


def kernel(fn: Callable[..., Any]) -> Callable[..., Any]:
    try:
        return njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return njit(nogil=True)(fn)
