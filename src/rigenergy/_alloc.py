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

#: What the processes that run the study's work (the command line, and every rule job: the Snakefile
#: sets them for the jobs it starts) ask of numpy where the variable is not set already
#: (:func:`job_environment`). numpy reads both when it is imported, so they are set before. Measured on
#: the discrepancy job of the shipped workflow (2-core VM, 2026-12-18, two runs each): 26.1-27.8 s of
#: CPU and 20.8-21.4 s wall without them, 15.2-17.7 s and 14.8-17.3 s with them.
JOB_ENVIRONMENT = {
    # numpy's BLAS (OpenBLAS) on one thread: the study's matrix products are small (a log's samples
    # against a few basis vectors), and OpenBLAS's idle threads busy-wait after every call on the
    # other core, which the workflow's second job needs (perf: blas_thread_server, 22 % of the
    # discrepancy job's samples); one thread also gives the same sums whatever the machine's core count
    "OPENBLAS_NUM_THREADS": "1",
    # no transparent huge pages for numpy's arrays (numpy asks for them on arrays of 4 MB and more):
    # with them the kernel zeroed pages for about 4 s of the same job (clear_page_erms, 17 % of the
    # samples; its system time 4.5-5.2 s, without them 0.4-0.5 s)
    "NUMPY_MADVISE_HUGEPAGE": "0",
}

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


def job_environment(environ=None) -> dict:
    """Set the keys of :data:`JOB_ENVIRONMENT` that ``environ`` (default ``os.environ``) lacks; a value
    the user set stays. Returns what was set. Takes effect for numpy in processes started afterwards,
    and in this one if numpy is not imported yet."""
    environ = os.environ if environ is None else environ
    added = {k: v for k, v in JOB_ENVIRONMENT.items() if k not in environ}
    environ.update(added)
    return added
