"""Allocator tuning for array-heavy simulation code (Linux/glibc only).

A quasi-static run allocates a few hundred arrays of about 200 kB each. Above glibc's mmap
threshold every such array is a fresh mmap whose pages fault in on first touch; on the machines
we measured that is 5x slower per operation than reusing heap memory (benchmarks/bench_qss.py
prints both). Raising the threshold keeps such blocks in the heap. Set RIGENERGY_NO_MALLOPT=1 to
leave the allocator alone.
"""

from __future__ import annotations

import ctypes
import os
import sys

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD_BYTES = 256 * 1024 * 1024
_TRIM_THRESHOLD_BYTES = 512 * 1024 * 1024
applied = False


def tune() -> bool:
    """Apply the tuning once; returns whether it is in effect."""
    global applied
    if applied or os.environ.get("RIGENERGY_NO_MALLOPT") or not sys.platform.startswith("linux"):
        return applied
    try:
        libc = ctypes.CDLL("libc.so.6")
        ok = libc.mallopt(M_MMAP_THRESHOLD, _MMAP_THRESHOLD_BYTES) == 1
        ok = ok and libc.mallopt(M_TRIM_THRESHOLD, _TRIM_THRESHOLD_BYTES) == 1
    except (OSError, AttributeError):
        ok = False
    applied = ok
    return applied
