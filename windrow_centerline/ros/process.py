"""Process settings for streaming large clouds: the allocator, and BLAS threads.

Keep glibc from mapping and unmapping a fresh region for every multi-megabyte cloud.

rclpy takes each message into a newly allocated buffer. Above glibc's mmap threshold every
such buffer is a fresh mapping whose pages fault in one by one: measured here, taking a 6 MB
cloud cost 9 ms that way and 2.6 ms with the threshold raised. The heap keeps the memory
instead; resident memory stays flat because the same sizes are reused.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD = 32 * 1024 * 1024  # glibc's upper limit on 64-bit
_TRIM_THRESHOLD = 256 * 1024 * 1024
_TOP_PAD = 64 * 1024 * 1024  # the heap grows by this much at once: a cloud's buffers rarely grow it


def keep_large_buffers() -> bool:
    """Raise the mmap and trim thresholds and the top pad (glibc only); False where that is not possible."""
    name = ctypes.util.find_library('c')
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return all(bool(mallopt(option, value)) for option, value in (
        (_M_MMAP_THRESHOLD, _MMAP_THRESHOLD), (_M_TRIM_THRESHOLD, _TRIM_THRESHOLD), (_M_TOP_PAD, _TOP_PAD)))


def single_threaded_blas() -> bool:
    """One BLAS thread: the core's matrix products are 2 x 3 by 3 x N, too small to share, and
    OpenBLAS's idle workers spin. Measured here: the node's BLAS worker burned a third of a
    core during a 3x replay, slowing the callback it was meant to help."""
    try:
        from threadpoolctl import threadpool_limits  # noqa: PLC0415 - optional: without it BLAS keeps its threads
    except ImportError:
        return False
    threadpool_limits(limits=1, user_api='blas')
    return True


def tune_process() -> None:
    """Both, before the first cloud."""
    keep_large_buffers()
    single_threaded_blas()
