"""Per-thread scratch buffers for the per-frame temporaries of the opencv backend.

A frame-sized temporary allocated and freed per frame makes the C allocator hand its pages back to
the operating system and fault them in again on the next frame (glibc trims the heap top once the
free space there exceeds its threshold); in a virtual machine each page fault costs microseconds,
more than the arithmetic on that page. The hot paths therefore write their frame-sized
temporaries into buffers kept per thread and per (purpose, shape, dtype), and only results handed
back to a caller are fresh arrays. A buffer's content is undefined when it is handed out.
"""

from __future__ import annotations

import threading

import numpy as np

MAX_BUFFERS = 64  # per thread; the pool is emptied when a new key would exceed it (new frame sizes)

_local = threading.local()


def scratch(purpose: str, shape: tuple[int, ...], dtype: type | np.dtype) -> np.ndarray:
    """A C-contiguous array of ``shape`` and ``dtype`` owned by this thread for ``purpose`` (content undefined).

    The same call in the same thread returns the same array, so a caller must be done with it
    before asking again for the same purpose.
    """
    pool: dict | None = getattr(_local, "pool", None)
    if pool is None:
        pool = _local.pool = {}
    key = (purpose, tuple(int(s) for s in shape), np.dtype(dtype).str)
    buffer = pool.get(key)
    if buffer is None:
        if len(pool) >= MAX_BUFFERS:
            pool.clear()
        buffer = pool[key] = np.empty(key[1], dtype=dtype)
    return buffer
