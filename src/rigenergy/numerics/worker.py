"""One persistent helper thread per process that runs compiled (``nogil``) functions beside the
caller, for kernels that split one run between two cores (:mod:`rigenergy.simulation.qss_kernel`).

The caller hands the helper a function and its arguments (:func:`submit`) and then does its own
part; the two share the work through atomic claims (:mod:`rigenergy.numerics.atomic`), so the
caller never waits for the helper to start: if it starts late (the other core is busy), or not at
all, the caller has claimed the work itself and the result is the same. Jobs run one at a time,
in order. The thread starts on the first submit, is a daemon, and is replaced in a forked child
(where threads do not survive). ``RIGENERGY_THREADS=1``, or a machine with one CPU, turns it off
(:func:`available` is False and callers run their serial path).
"""

from __future__ import annotations

import logging
import os
import queue
import threading

_state: dict = {"queue": None, "pid": None}
_lock = threading.Lock()


def available() -> bool:
    """Whether a helper thread may be used: more than one CPU and not turned off."""
    return os.environ.get("RIGENERGY_THREADS", "") != "1" and (os.cpu_count() or 1) > 1


def _loop(jobs: queue.SimpleQueue) -> None:
    while True:
        fn, args = jobs.get()
        try:
            fn(*args)
        except Exception:  # the caller claims whatever the helper did not do; the thread lives on
            logging.getLogger(__name__).exception("rigenergy helper thread: job %r failed", fn)


def _reset_in_child() -> None:
    """After a fork: the parent's thread is not in the child, and its lock may be held there."""
    global _lock
    _lock = threading.Lock()
    _state.update(queue=None, pid=None)


os.register_at_fork(after_in_child=_reset_in_child)


def submit(fn, args: tuple) -> None:
    """Run ``fn(*args)`` on the helper thread (started on first use)."""
    with _lock:
        if _state["queue"] is None or _state["pid"] != os.getpid():
            jobs: queue.SimpleQueue = queue.SimpleQueue()
            threading.Thread(target=_loop, args=(jobs,), name="rigenergy-helper", daemon=True).start()
            _state.update(queue=jobs, pid=os.getpid())
        jobs = _state["queue"]
    jobs.put((fn, args))


__all__ = ["available", "submit"]
