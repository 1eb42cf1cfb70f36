"""The whole workflow: `snakemake --cores 2 report` on a clean copy of the repository with the
default config (issue 17: <= 60 s on 2 cores; the per-stage wall and CPU times come from
Snakemake's benchmark files), then a no-change rerun (<= 5 s). The jobs import the copy's ``src`` (PYTHONPATH), so the
numba kernels compile from empty caches, as on a fresh clone (before 2026-12-18 they imported the
working tree's source and loaded its caches: about 15 s of CPU less than a clean run).

On a shared machine the wall time depends on the other load, so the run also reports the CPU
seconds of Snakemake and all its jobs (``RUSAGE_CHILDREN``): CPU / 2 is what the clean run needs
at least on an idle 2-core machine, and is printed as a goal line of its own. The per-stage CPU
seconds of the benchmark files are lower bounds (Snakemake samples a job every second for 30 s,
then every 30 s, and misses what follows the last sample)."""

from __future__ import annotations

import csv
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import ROOT, goal, report, save


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _snakemake(repo: Path, *args: str) -> tuple[float, float]:
    """(wall seconds, CPU seconds of Snakemake and its jobs) of one call."""
    exe = Path(sys.executable).parent / "snakemake"
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    # a clean copy: the jobs import the copy's library (not the editable install's or PYTHONPATH's
    # source, whose __pycache__ holds the numba caches of earlier runs), so every kernel compiles
    # into the copy's own, empty caches as on a fresh clone
    env["PYTHONPATH"] = str(repo / "src")
    env.pop("NUMBA_CACHE_DIR", None)
    cpu, t = _cpu_children(), time.perf_counter()
    subprocess.run([str(exe), *args], cwd=repo, env=env, check=True, capture_output=True, text=True)
    return time.perf_counter() - t, _cpu_children() - cpu


def main() -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        repo = Path(tmp) / "repo"
        repo.mkdir()
        shutil.copy2(ROOT / "Snakefile", repo / "Snakefile")
        for name in ("workflow", "config", "src", "data"):
            shutil.copytree(ROOT / name, repo / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        clean, clean_cpu = _snakemake(repo, "--cores", "2", "report")
        rows.append(report("snakemake --cores 2 report, clean copy", clean, 300.0, cpu_s=round(clean_cpu, 1)))
        rows.append(goal("whole study: clean `snakemake --cores 2 report`", clean, 60.0))
        rows.append(goal("whole study: clean run's CPU / 2 (idle 2-core bound)", clean_cpu / 2, 60.0))
        stages = []
        for p in sorted((repo / "results" / "benchmarks").rglob("*.tsv")):
            with p.open() as fh:
                r = list(csv.DictReader(fh, delimiter="\t"))
            stages.append((str(p.relative_to(repo / "results" / "benchmarks").with_suffix("")), float(r[-1]["s"]),
                           float(r[-1]["cpu_time"])))
        for name, s, cpu in sorted(stages, key=lambda x: -x[2]):
            print(f"    stage {name:<52s} {s:8.2f} s   cpu {cpu:8.2f} s")
        print(f"    stages with a benchmark file: cpu {sum(x[2] for x in stages):.1f} s; Snakemake and all jobs: "
              f"cpu {clean_cpu:.1f} s")
        rerun, rerun_cpu = _snakemake(repo, "--cores", "2", "report")
        rows.append(report("no-change rerun", rerun, 10.0, cpu_s=round(rerun_cpu, 2)))
        rows.append(goal("whole study: no-change rerun", rerun, 5.0))
    return rows


if __name__ == "__main__":
    save(main(), "bench_workflow")
