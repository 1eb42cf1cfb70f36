"""Ingest stage (rigenergy.study.ingest): one hour at 10 Hz (target < 1 s) and 24 hours at 100 Hz,
about 8.6 million rows, resampled to the 10 Hz grid (target < 60 s within 2 GB peak memory).

The logs are synthetic (tests/ingest_helpers.py: consistent with the test vehicle, jitter, dropped
rows, empty cells) and made in a temporary directory. Each run of the big log is a child process,
so that its peak resident memory (resource.getrusage, RUSAGE_SELF) is the ingest's alone. Both
cases time the whole stage: read, check, clean, and write the table, quality record and figure.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# first: _common sets the job environment before numpy is imported
from _common import ROOT, goal, median_time, report, save

import numpy as np


sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "unit"))  # ingest_helpers.py lives beside the ingest tests

GB = 1024**3


def make_log(raw_dir: Path, log_id: str, duration_s: float, rate_hz: float, seed: int) -> Path:
    """A raw directory with one synthetic log written in chunks (the big one does not fit a list of rows)."""
    import ingest_helpers as h

    raw_dir.mkdir(parents=True, exist_ok=True)
    path = raw_dir / f"{log_id}.csv"
    chunk_s = 3600.0
    rng = np.random.default_rng(seed)
    with path.open("wb") as fh:
        fh.write("".join(f"{m}\n" for m in h.METADATA).encode())
        fh.write((",".join(h.COLUMNS) + "\n").encode())
        start = 0.0
        while start < duration_s:
            span = min(chunk_s, duration_s - start)
            cols = h.make_signals(duration_s=span, rate_hz=rate_hz, seed=int(rng.integers(1 << 31)),
                                  drop_fraction=0.002)
            cols["time_s"] = np.round(cols["time_s"] + start, 3)
            # SOC, temperature: continue across chunks rather than restart
            cols["battery_soc_pct"] = np.round(cols["battery_soc_pct"] - 10.0 * start / duration_s, 2)
            n = len(cols["time_s"])
            empty = tuple((int(r), h.COLUMNS[int(c)]) for r, c in
                          zip(rng.integers(1, n, max(1, n // 20000)), rng.integers(1, len(h.COLUMNS), max(1, n // 20000))))
            text = h.csv_bytes(cols, metadata=(), empty=empty)
            fh.write(text.split(b"\n", 1)[1])  # without the header
            start += span
    h.write_manifest(raw_dir, [h.entry(log_id)])
    return path


def ingest_once(raw_dir: Path, out_dir: Path) -> float:
    from rigenergy.study.ingest.stage import ingest

    t = time.perf_counter()
    ingest(raw_dir, out_dir, ROOT / "config" / "vehicles")
    return time.perf_counter() - t


def child(raw_dir: str, out_dir: str) -> None:
    """Run one ingest and print its time and this process's peak RSS as JSON."""
    import rigenergy.plotting.style  # noqa: F401  (imports are not the stage's time)
    import rigenergy.study.ingest.stage  # noqa: F401

    seconds = ingest_once(Path(raw_dir), Path(out_dir))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux
    print(json.dumps({"seconds": seconds, "peak_rss_bytes": peak}))


def main() -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_ingest_") as tmp:
        tmp = Path(tmp)
        # ---- one hour at 10 Hz, in this process
        make_log(tmp / "hour", "hour", 3600.0, 10.0, seed=1)
        from rigenergy.study.ingest.clean import clean_log
        from rigenergy.study.ingest.logfile import read_log
        from rigenergy.parameters.vehicle import load_vehicle

        k = [0]

        def run():
            k[0] += 1
            ingest_once(tmp / "hour", tmp / f"out_hour_{k[0]}")

        rows.append(report("ingest 1 h @ 10 Hz (read, clean, write, figure)", median_time(run, 7), 1.0,
                           rows=36000))
        vehicle = load_vehicle(ROOT / "config" / "vehicles" / "test_vehicle.yaml")
        rows.append(report("  of which read_log + clean_log", median_time(
            lambda: clean_log(read_log(tmp / "hour" / "hour.csv"), vehicle), 7), None))

        # ---- 24 hours at 100 Hz, each run in a child process
        t = time.perf_counter()
        path = make_log(tmp / "day", "day", 86400.0, 100.0, seed=2)
        print(f"  (generated {path.stat().st_size / 1e6:.0f} MB of CSV in {time.perf_counter() - t:.0f} s)", flush=True)
        results = []
        for i in range(3):
            out = subprocess.run([sys.executable, __file__, "--child", str(tmp / "day"), str(tmp / f"out_day_{i}")],
                                 capture_output=True, text=True, cwd=Path(__file__).parent)
            if out.returncode != 0:
                raise SystemExit(f"child failed:\n{out.stderr[-3000:]}")
            results.append(json.loads(out.stdout.strip().splitlines()[-1]))
        seconds = float(np.median([r["seconds"] for r in results]))
        peak = max(r["peak_rss_bytes"] for r in results)
        with open(tmp / "out_day_0" / "day.quality.json", encoding="utf-8") as fh:
            q = json.load(fh)
        rows.append(report("ingest 24 h @ 100 Hz -> 10 Hz grid", seconds, 60.0, rows=q["rows"]["read"],
                           grid_points=q["grid"]["points"], peak_rss_GB=round(peak / GB, 2),
                           memory_ratio_to_2GB=round(peak / (2 * GB), 2)))
        rows.append(goal("ingest 24 h @ 100 Hz: time", seconds, 30.0))
        rows.append(goal("ingest 24 h @ 100 Hz: peak memory (RSS of the child)", peak / GB, 2.0, unit="GB"))
    return rows


if __name__ == "__main__":
    if "--child" in sys.argv:
        i = sys.argv.index("--child")
        child(sys.argv[i + 1], sys.argv[i + 2])
    else:
        save(main(), "bench_ingest")
