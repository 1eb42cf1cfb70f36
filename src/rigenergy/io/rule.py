"""What every rule script of the workflow calls first.

:func:`start` sends INFO messages, warnings and tracebacks of the job to the rule's log file
(``log:`` of the rule, which Snakemake names when a job fails) and applies the allocator tuning
of :mod:`rigenergy._alloc` (the library never changes the allocator on import). It also installs
the job's fault handling (docs/reliability.md):

- an error the user can act on (:class:`~rigenergy.errors.RigenergyError`, or an ``OSError``
  such as a full disk or a read-only directory) ends the job with exit status 2 and ONE line,
  ``rigenergy: error: <file, key or limit>: <what was expected>``, on the console's stderr and as
  the last line of the rule log; its traceback goes to ``<log>.traceback`` beside the log (the
  default profile shows failed logs on the console, so the log itself holds no traceback);
- any other exception (a bug) ends the job with exit status 1, its traceback in the rule log and
  one line on the console;
- SIGTERM raises :class:`SystemExit` in the job, so its atomic writes remove their temporaries;
  raised inside a finaliser, where Python drops it, it is raised again (:func:`_unraisable`), and a
  job still alive :data:`TERMINATE_GRACE_S` after SIGTERM ends without its clean-up;
- on Linux the job asks the kernel for SIGTERM when Snakemake dies (``PR_SET_PDEATHSIG``): a
  Snakemake killed with SIGKILL leaves no orphaned job behind.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import traceback
from pathlib import Path

from rigenergy import _alloc
from rigenergy.errors import RigenergyError, error_line

#: Exit status of a job that ends in an error the user can act on (the command line's status too).
USER_ERROR_STATUS = 2
_PR_SET_PDEATHSIG = 1


#: Where a failed job records its log (relative to the workflow directory, the job's working
#: directory); read and removed by the Snakefile's onerror handler.
FAILED_LOGS = ".snakemake/rigenergy-failed-logs.txt"


def _excepthook(log_path: str, rule: str):
    def hook(kind, exc, tb):
        if issubclass(kind, KeyboardInterrupt):
            sys.__excepthook__(kind, exc, tb)
            return
        expected = isinstance(exc, (RigenergyError, OSError))
        line = f"rigenergy: error: {error_line(exc)}"
        text = "".join(traceback.format_exception(kind, exc, tb))
        logging.shutdown()  # flush what the job logged before the error line
        try:
            sys.stderr.flush()
        except (OSError, ValueError):
            pass
        try:
            if expected:
                Path(f"{log_path}.traceback").write_text(text, encoding="utf-8")
            with open(log_path, "a", encoding="utf-8") as fh:
                if not expected:
                    fh.write(text)
                fh.write(f"{line}\n")
        except OSError:  # the log itself cannot be written (the disk is full): the console still tells
            pass
        try:  # for the Snakefile's onerror, which prints each failed job's last log line
            with open(FAILED_LOGS, "a", encoding="utf-8") as fh:
                fh.write(f"{log_path}\n")
        except OSError:
            pass
        console = sys.__stderr__
        if console is not None:
            console.write(f"{line} (rule {rule}, log {log_path})\n")
            console.flush()
        os._exit(USER_ERROR_STATUS if expected else 1)

    return hook


#: Seconds a job may take to end after SIGTERM before it is ended without its clean-up (a backstop).
TERMINATE_GRACE_S = 10
#: Seconds after a dropped SystemExit (:func:`_unraisable`) that it is raised again.
_RETRY_S = 0.005
_terminating = {"signum": 0, "hook": None}


def _terminate(signum, frame):  # noqa: ARG001 (signal handler signature)
    if not _terminating["signum"]:
        _terminating["signum"] = signum
        import threading

        threading.Thread(target=_backstop, args=(128 + signum,), name="rigenergy-terminate", daemon=True).start()
    raise SystemExit(128 + _terminating["signum"])


def _backstop(status: int) -> None:
    import time

    time.sleep(TERMINATE_GRACE_S)
    os._exit(status)


def _unraisable(args) -> None:
    """``sys.unraisablehook`` of a job: the SystemExit of :func:`_terminate` raised inside a
    finaliser (a ``__del__``, a weakref callback: the handler runs wherever the main thread is)
    is printed and dropped by Python, and the job would run on to its end (measured: a DDP job
    killed with Snakemake wrote every case). It is raised again a moment later (SIGALRM, handled
    by :func:`_terminate`), in the job's own code; anything else goes to the previous hook."""
    if _terminating["signum"] and isinstance(args.exc_value, SystemExit) and threading_main():
        signal.signal(signal.SIGALRM, _terminate)
        signal.setitimer(signal.ITIMER_REAL, _RETRY_S)
        return
    (_terminating["hook"] or sys.__unraisablehook__)(args)


def die_with_parent() -> bool:
    """Ask the kernel to send SIGTERM to this process when its parent (Snakemake) dies; exit at
    once if it has already died. Linux only (elsewhere a no-op returning False)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        parent = os.getppid()
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):  # pragma: no cover - no libc or no prctl
        return False
    if os.getppid() != parent:  # the parent died between reading it and the request
        os._exit(128 + int(signal.SIGTERM))
    return True


def start(smk) -> logging.Logger:
    """Set up a rule job: logging (INFO and up), warnings and stderr to ``smk.log[0]``, allocator
    tuned, fault handling installed (module docstring), the job's threads those of its rule
    (:func:`job_threads`)."""
    log_path = str(smk.log[0])
    Path(f"{log_path}.traceback").unlink(missing_ok=True)
    logging.basicConfig(filename=log_path, filemode="w", level=logging.INFO,
                        format="%(levelname)s %(message)s", force=True)
    logging.captureWarnings(True)
    sys.stderr = open(log_path, "a")  # noqa: SIM115 (open for the job's lifetime)
    sys.excepthook = _excepthook(log_path, smk.rule)
    if threading_main():
        signal.signal(signal.SIGTERM, _terminate)
        if sys.unraisablehook is not _unraisable:
            _terminating["hook"] = sys.unraisablehook
            sys.unraisablehook = _unraisable
    die_with_parent()
    _alloc.tune()
    job_threads(getattr(smk, "threads", None))
    return logging.getLogger(f"rigenergy.rule.{smk.rule}")


def job_threads(threads) -> None:
    """The job computes on the cores Snakemake gave it (the rule's ``threads:``, 1 unless it says
    more, scaled down to ``--cores``): numba's parallel kernels use that many threads, and with one
    the compiled QSS engine's helper thread is off (``RIGENERGY_THREADS=1``). Otherwise a job of one
    thread beside another job ran two threads on two cores, e.g. the estimation's GA (the same
    numbers on one thread; its CPU time 5.0-5.1 s on two threads, 4.5 s on one). None (a caller that
    is not Snakemake): nothing changes."""
    if threads is None:
        return
    n = max(1, int(threads))
    if "numba" in sys.modules:  # imported with the job's library modules: its thread pool is up
        import numba

        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    else:  # read when numba is imported
        os.environ["NUMBA_NUM_THREADS"] = str(n)
    if n == 1:
        os.environ.setdefault("RIGENERGY_THREADS", "1")


def threading_main() -> bool:
    """Whether this is the main thread (signal handlers can only be installed there)."""
    import threading

    return threading.current_thread() is threading.main_thread()
