"""One persistent helper thread per process that runs compiled (``nogil``) functions beside the
caller, for kernels that split one run between two cores (:mod:`rigenergy.simulation.qss_kernel`).

The caller hands the helper a function and its arguments (:func:`submit`) and then does its own
part; the two share the work through atomic claims (:mod:`rigenergy.numerics.atomic`), so the
caller never waits for the helper to start: if it starts late (the other core is busy), or not at
all, the caller has claimed the work itself and the result is the same. Jobs run one at a time,
in order. The thread starts on the first submit, is a daemon, and is replaced in a forked child
(where threads do not survive). ``RIGENERGY_THREADS=1``, or a process that may use only one CPU
(its affinity), turns it off (:func:`available` is False and callers run their serial path).
"""

from __future__ import annotations

import logging
import os
import queue
import threading

_state: dict = {"queue": None, "pid": None, "thread": None}
_lock = threading.Lock()


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity: taskset, a container's or a batch job's
    CPU set), not the machine's."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def available() -> bool:
    """Whether a helper thread may be used: more than one usable CPU and not turned off."""
    return os.environ.get("RIGENERGY_THREADS", "") != "1" and usable_cpus() > 1


def _loop(jobs: queue.SimpleQueue) -> None:
    while True:
        fn, args = jobs.get()
        try:
            fn(*args)
        except Exception:  # the caller claims whatever the helper did not do; the thread lives on
            logging.getLogger(__name__).exception("rigenergy helper thread: job %r failed", fn)
        finally:
            del fn, args  # the job's arrays (a caller's result among them) are not kept alive here


def _reset_in_child() -> None:
    """After a fork: the parent's thread is not in the child, and its lock may be held there."""
    global _lock
    _lock = threading.Lock()
    _state.update(queue=None, pid=None, thread=None)


os.register_at_fork(after_in_child=_reset_in_child)


def submit(fn, args: tuple) -> None:
    """Run ``fn(*args)`` on the helper thread (started on first use)."""
    with _lock:
        thread = _state.get("thread")
        if _state["queue"] is None or _state["pid"] != os.getpid() or not thread.is_alive():
            jobs: queue.SimpleQueue = queue.SimpleQueue()
            thread = threading.Thread(target=_loop, args=(jobs,), name="rigenergy-helper", daemon=True)
            thread.start()
            _state.update(queue=jobs, pid=os.getpid(), thread=thread)
        jobs = _state["queue"]
    jobs.put((fn, args))


__all__ = ["available", "submit", "usable_cpus"]
