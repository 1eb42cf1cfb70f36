"""The whole pipeline on the shipped logs (a reduced config): byte-identical reruns of every
result, and a run killed mid-way that resumes with the plain command and ends with the same report.

A run killed with SIGTERM (``kill``, Ctrl-C) resumes with the plain command. After a hard crash
(SIGKILL, power loss) Snakemake keeps its directory lock: ``snakemake --unlock`` once, then the plain
command resumes the same way (outputs are written atomically, so nothing half-written looks complete)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

#: smaller budgets, same structure (the overlay is merged into config/config.yaml). The calibration
#: seeds differ from the committed record's, so rule discrepancy_calibration computes (the path the
#: interrupted run is killed in); one seed is enough for that: the job still takes several seconds
#: and two threads, and its result has every key the downstream stages and the report read.
REDUCED = {
    "estimation": {"ga": {"pop_size": 8, "n_gen": 3}, "hybrid_ga": {"pop_size": 6, "n_gen": 2}, "map_points": 9},
    "design": {"sensitivity": {"global": {"base_samples": 16, "num_resamples": 20}},
               "configurations": {"robustness": {"samples": 24}}},
    "ddp": {"grid": {"ds_m": 4.0, "n_speeds": 120}},
    "discrepancy": {"calibration": {"seeds": [1001]}},
}


def _copy(dest: Path, wf) -> Path:
    wf.copy_repository(dest, extra=("data", "profiles"))
    cfg = yaml.safe_load((dest / "config/config.yaml").read_text())

    def merge(a, b):
        for k, v in b.items():
            a[k] = merge(a.get(k, {}), v) if isinstance(v, dict) else v
        return a

    (dest / "config/config.yaml").write_text(yaml.safe_dump(merge(cfg, REDUCED), sort_keys=False))
    return dest


def _results(repo: Path, wf) -> dict:
    files = [repo / "reports" / "report.html"] + sorted(
        p for p in (repo / "results").rglob("*") if p.is_file() and p.suffix in (".json", ".png", ".csv", ".parquet", ".yaml")
        and "benchmarks" not in p.parts and p.name != "timings.json")
    return {str(p.relative_to(repo)): wf.comparable(p) for p in files}


#: the two builds of this module (fixture -> build spec): each a fresh copy with the reduced config
#: in which ``snakemake --cores 2 report`` runs; started in the background at the start of the
#: session (tests/conftest.py), so that they overlap the unit tests
BACKGROUND_BUILDS = {
    "reference": ("pipeline_reference", lambda base, wf: _copy(base / "ref", wf), ("--cores", "2", "report")),
    "again": ("pipeline_again", lambda base, wf: _copy(base / "again", wf), ("--cores", "2", "report")),
}


@pytest.fixture(scope="module")
def reference(wf):
    repo = wf.build(*BACKGROUND_BUILDS["reference"])
    return repo, _results(repo, wf)


@pytest.fixture(scope="module")
def again(wf) -> Path:
    """A second, independent build: a fresh copy of the repository with the same config."""
    return wf.build(*BACKGROUND_BUILDS["again"])


def _from_calibration_on(repo: Path, wf) -> list[tuple[str, list[str]]]:
    """(rule, outputs and logs) of rule discrepancy_calibration and of every job after it, as a dry
    run with ``--forcerun discrepancy_calibration`` schedules them."""
    out = wf.run_snakemake(repo, "--dry-run", "--cores", "1", "--quiet", "host", "--forcerun",
                           "discrepancy_calibration", "--", "report")
    jobs = []
    for line in out.splitlines():
        m = re.match(r"^(?:local)?rule (\w+):$", line.strip())
        if m:
            jobs.append((m.group(1), []))
        elif jobs and line.strip().startswith(("output:", "log:")):
            jobs[-1][1].extend(p.strip() for p in line.split(":", 1)[1].split(","))
    return jobs


def test_full_pipeline_builds_every_stage(reference):
    repo, files = reference
    for part in ("results/logs/tv-track-01.parquet", "results/estimation/transmission.json",
                 "results/validation/battery/tv-battery-01.json", "results/discrepancy/findings.json",
                 "results/discrepancy/calibration.json",
                 "results/sensitivity/global.json", "results/configurations/summary.json"):
        assert part in files, part
    html = (repo / "reports/report.html").read_text()
    for anchor in ("data", "battery", "estimation", "torque-converter", "discrepancy", "boomer", "duty",
                   "sensitivity", "sizing", "configurations", "gear", "ddp", "runs", "provenance"):
        assert f'<section id="{anchor}">' in html, anchor


def test_same_config_gives_byte_identical_results(reference, again, wf):
    _, files = reference
    again = _results(again, wf)
    assert set(again) == set(files)
    different = [k for k in files if files[k] != again[k]]
    assert not different, different


def test_interrupted_run_resumes_to_the_same_report(reference, again, tmp_path, wf):
    """A run killed mid-way, in the discrepancy calibration, resumes with the plain command to the
    reference's results. The run starts where the calibration is next: a copy of the independent
    build ``again`` (results and Snakemake's metadata) without the outputs and logs of the
    calibration and of every job after it -- the state a run from scratch is in when the
    calibration starts (a two-thread job: nothing else runs beside it), without rebuilding the
    upstream stages a third time. Every compared file is still made apart from the reference."""
    _, files = reference
    repo = tmp_path / "killed"
    shutil.copytree(again, repo, symlinks=True, ignore=shutil.ignore_patterns("__pycache__", "locks"))
    redo = _from_calibration_on(repo, wf)
    assert "discrepancy_calibration" in {rule for rule, _ in redo}, redo
    assert {"discrepancy", "html_report"} <= {rule for rule, _ in redo}, redo
    for _, paths in redo:
        for p in paths:
            path = repo / p
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
    assert {rule for rule, _ in wf.dry_run_jobs(repo, "report")} == {rule for rule, _ in redo}
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.Popen([wf.snakemake, "--cores", "2", "report"], cwd=repo, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    # kill while the discrepancy calibration runs: a job that takes both cores for several seconds, so
    # no other job finishes at that moment. Snakemake 9.27.1's SIGTERM handler takes the scheduler's
    # (non-reentrant) lock; a signal that lands while the scheduler itself holds it -- when a job
    # finishes -- deadlocks Snakemake (docs/report.md), which this test is not about.
    marker = repo / "results/logs/discrepancy_calibration.log"
    deadline = time.time() + 300
    while not marker.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(2.0)  # then kill the run (and its jobs) as `kill` or Ctrl-C would
    assert proc.poll() is None, "the run ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=120)
    assert not (repo / "reports/report.html").exists()
    wf.run_snakemake(repo, "--cores", "2", "report")  # the plain command resumes
    resumed = _results(repo, wf)
    assert set(resumed) == set(files)
    different = [k for k in files if files[k] != resumed[k]]
    assert not different, different
