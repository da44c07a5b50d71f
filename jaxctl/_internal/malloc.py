"""Allocator setting for repeated XLA:CPU calls: keep freed memory instead of returning it.

XLA:CPU takes the buffers of a call's intermediates from the C library's ``malloc``. With glibc's
defaults, blocks above its mmap threshold are mapped for each call and unmapped when freed, so every
call touches fresh pages: one minor page fault per 4 KiB. For the shared-matrix QP batch of
``benchmarks/qp.py`` (1,024 four-tank QPs) that is ~10,000 faults per call and a quarter of its time
(measured December 2026, one core: 83 us per QP with these settings against 111-115 without).
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["keep_freed_memory"]

# mallopt parameters of glibc's <malloc.h>
_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_MAX = -4
_INT_MAX = 2**31 - 1


def keep_freed_memory(top_pad_bytes: int = 64 << 20) -> bool:
    """Make glibc's ``malloc`` keep the memory that is freed, for the rest of the process.

    Large blocks come from the heap instead of fresh mappings (``M_MMAP_MAX = 0``), the heap is
    never trimmed (``M_TRIM_THRESHOLD``) and grows in steps of ``top_pad_bytes`` (``M_TOP_PAD``).
    Repeated calls of a compiled function then reuse pages that are already mapped (measured: ~3
    instead of ~12,000 faults per call on an idle machine; 800-2,500 while another process keeps a
    core busy, as some buffers then come from other threads' arenas). The cost: the
    process keeps its peak heap size until it exits. Call it once, early (before large arrays
    exist); it affects the whole process, JAX and everything else in it.

    Args:
        top_pad_bytes: extra bytes requested from the system whenever the heap grows (>= 0).

    Returns:
        True if the settings were applied, False where the C library is not glibc (nothing changed).

    Raises:
        ValueError: ``top_pad_bytes`` negative or above ``2**31 - 1``.
    """
    if not (isinstance(top_pad_bytes, int) and 0 <= top_pad_bytes <= _INT_MAX):
        raise ValueError(f"top_pad_bytes must be an int in [0, 2**31 - 1], got {top_pad_bytes!r}")
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt, _ = libc.mallopt, libc.gnu_get_libc_version  # the second exists in glibc only
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    settings = ((_M_MMAP_MAX, 0), (_M_TRIM_THRESHOLD, _INT_MAX), (_M_TOP_PAD, top_pad_bytes))
    return all(mallopt(param, value) == 1 for param, value in settings)
