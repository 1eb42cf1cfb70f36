"""Shared helpers for the benchmarks: medians of repeated timings and a target check line."""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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
