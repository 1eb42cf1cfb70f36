"""Shared helpers for the benchmarks: medians of repeated timings and a target check line."""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from rigenergy._alloc import job_environment

ROOT = Path(__file__).resolve().parents[1]
# the environment of the command line and the rule jobs (numpy's BLAS on one thread, no huge pages),
# for what the benchmarks run in their own process and start: set before numpy is imported (every
# benchmark imports this module first; rigenergy._alloc imports nothing heavy)
job_environment()


def median_time(fn, repeat: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def report(name: str, seconds: float, target_s: float | None = None, **extra) -> dict:
    row = {"benchmark": name, "median_s": seconds}
    line = f"{name:<48s} median {seconds * 1e3:10.2f} ms"
    if target_s is not None:
        row.update(target_s=target_s, ratio_to_target=seconds / target_s, meets_target=seconds <= target_s)
        line += f"   target {target_s * 1e3:9.1f} ms   ratio {seconds / target_s:5.2f}   {'OK' if seconds <= target_s else 'MISSED'}"
    for k, v in extra.items():
        row[k] = v
        line += f"   {k}={v}"
    print(line, flush=True)
    return row


def save(rows: list[dict], name: str) -> None:
    out = ROOT / "benchmarks" / "results"
    out.mkdir(exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(rows, indent=2, sort_keys=True) + "\n")


# ----------------------------------------------------------------------------- goals (issue 17)
# The machine is shared: absolute times move with the load. Every goal is therefore measured in
# interleaved rounds (each candidate and its reference once per round, in turn), reported as the
# median, and, where the goal is a ratio, as the ratio of the medians of the same run. The load
# average at the time is printed with each goal.

def load_note() -> str:
    import os

    la = os.getloadavg()
    return f"load {la[0]:.1f}/{la[1]:.1f} on {os.cpu_count()} cpus"


def interleaved(fns: dict, rounds: int, warmup: int = 1) -> dict:
    """{name: [seconds per round]} with the functions called in turn in every round (wall time)."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    out = {k: [] for k in fns}
    for r in range(rounds):
        names = list(fns)
        names = names[r % len(names):] + names[:r % len(names)]  # rotate who goes first
        for k in names:
            t = time.perf_counter()
            fns[k]()
            out[k].append(time.perf_counter() - t)
    return out


def cpu_time(fn) -> tuple[float, float]:
    """(wall, process CPU) seconds of one call: CPU time is less sensitive to other processes."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


GOALS: list[dict] = []


def goal(name: str, measured: float, limit: float, *, reference: float | None = None, ref_name: str = "",
         unit: str = "s", note: str = "") -> dict:
    """One goal line: measured value, reference (same run), ratio and PASS/FAIL.

    With ``reference``, the goal is ``measured / reference <= limit``; without, ``measured <= limit``
    (in ``unit``)."""
    if reference is not None:
        ratio = measured / reference
        ok = ratio <= limit
        line = (f"GOAL {name:<58s} {measured:10.4g} {unit:<3s} ref {reference:10.4g} {unit:<3s} ({ref_name})"
                f"  ratio {ratio:6.3f} <= {limit:g}  {'PASS' if ok else 'FAIL'}")
    else:
        ratio = measured / limit
        ok = measured <= limit
        line = f"GOAL {name:<58s} {measured:10.4g} {unit:<3s} limit {limit:g} {unit}  ratio {ratio:6.3f}  {'PASS' if ok else 'FAIL'}"
    line += f"   [{load_note()}]" + (f" {note}" if note else "")
    print(line, flush=True)
    row = {"goal": name, "measured": measured, "unit": unit, "limit": limit, "reference": reference,
           "reference_name": ref_name, "ratio": ratio, "pass": ok, "load": load_note(), "note": note}
    GOALS.append(row)
    return row


def exponent(sizes, costs) -> float:
    """The fitted exponent p of cost ~ size^p (least squares in log-log)."""
    import numpy as np

    return float(np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(costs, float)), 1)[0])
