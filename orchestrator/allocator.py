"""How this process's memory allocators treat freed memory: kept for the next use, or given back
to the system. One of two policies is chosen by the work the process does; both act under glibc
(and Arrow's pool) and do nothing elsewhere.

- :func:`keep_freed_memory`, for the dynamic programme: every backward step allocates and frees
  some forty arrays of a few hundred kB. glibc's malloc returns freed memory at the top of its heap
  to the system once more than its trim threshold lies there (128 kB at first, raised by the first
  large block freed, unless MALLOC_TRIM_THRESHOLD_ fixes it, as Dask's workers do); each step's
  arrays are then faulted in afresh and the UDDS optimum takes 13 s instead of 4 s (measured). Up
  to 256 MiB of freed memory is kept, blocks up to 32 MiB come from the heap.
- :func:`return_freed_memory`, for a run's writing and evaluation, which read its records a chunk
  at a time: glibc's mmap threshold is fixed at 128 kB (its default, which it otherwise raises to
  the largest block freed, so that later blocks of that size stay on the heap after use) and Arrow
  allocates from the system allocator instead of its own pool, which keeps what it once held.
  Measured on the evaluation of a 24-hour run's files: peak 290 MB with the defaults, 159 MB so.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3


def _mallopt():
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return None


def keep_freed_memory() -> None:
    mallopt = _mallopt()
    if mallopt is not None:
        mallopt(M_TRIM_THRESHOLD, 1 << 28)
        mallopt(M_MMAP_THRESHOLD, 1 << 25)


def return_freed_memory() -> None:
    mallopt = _mallopt()
    if mallopt is not None:
        mallopt(M_TRIM_THRESHOLD, 1 << 17)
        mallopt(M_MMAP_THRESHOLD, 1 << 17)
    import pyarrow as pa

    pa.set_memory_pool(pa.system_memory_pool())
