"""Fault injection through Snakemake (issue 14, docs/reliability.md; the library cases are in
tests/unit/test_faults.py).

- checks when the DAG is built: `snakemake -n report` fails with the same one line as
  `rigenergy simulate` (a bad vehicle file, a CSV cycle with a 500 % grade), and with one line for
  NaN in the config and for an unknown config key (no schema dump, no traceback);
- a failing rule job: one line on the console from the job and from the onerror handler, the
  failed log shown (default profile), no traceback, no outputs;
- SIGTERM and SIGKILL during a long rule, then a rerun: results byte-identical to a clean run
  (timing keys aside); after SIGKILL of Snakemake no job survives as an orphan.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]


def _env():
    return dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")


def snake(wf, repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([wf.snakemake, *args], cwd=repo, env=_env(), capture_output=True, text=True, timeout=600)


def cli(repo: Path, *args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).parent / "rigenergy"
    return subprocess.run([str(exe), *args], cwd=repo, env=_env(), capture_output=True, text=True, timeout=300)


def error_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.startswith("rigenergy: error:")]


def no_traceback(text: str) -> None:
    assert "Traceback" not in text and 'File "' not in text, text[-4000:]


@pytest.fixture
def repo(tmp_path, wf):
    return wf.copy_repository(tmp_path / "repo", extra=("data", "profiles"))


def _edit_config(repo: Path, edit) -> None:
    path = repo / "config/config.yaml"
    cfg = yaml.safe_load(path.read_text())
    edit(cfg)
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))


# ============================================================================ DAG-build checks

def test_dry_run_refuses_a_bad_vehicle_file_like_the_cli(repo, wf):
    path = repo / "config/vehicles/boomer.yaml"
    path.write_text(path.read_text().replace("mass_kg: ", "mass_kg: -", 1))
    dag = snake(wf, repo, "-n", "report")
    assert dag.returncode != 0
    no_traceback(dag.stdout + dag.stderr)
    line = error_lines(dag.stderr)
    run = cli(repo, "simulate", "--vehicle", "config/vehicles/boomer.yaml", "--cycle", "config/cycles/boomer_ramp.yaml")
    assert run.returncode == 2 and line == error_lines(run.stderr) and len(line) == 1
    assert "config/vehicles/boomer.yaml: key 'mass_kg'" in line[0]


def test_dry_run_refuses_a_csv_cycle_with_a_500_pct_grade_like_the_cli(repo, wf):
    path = repo / "config/cycles/track_shuttle.csv"
    lines = path.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln and ln[0].isdigit())
    t, v, _ = lines[k + 3].split(",")
    lines[k + 3] = f"{t},{v},500"
    path.write_text("\n".join(lines) + "\n")
    dag = snake(wf, repo, "-n", "report")
    assert dag.returncode != 0
    no_traceback(dag.stdout + dag.stderr)
    run = cli(repo, "simulate", "--vehicle", "config/vehicles/test_vehicle.yaml", "--cycle", "config/cycles/track_shuttle.csv")
    assert run.returncode == 2 and error_lines(dag.stderr) == error_lines(run.stderr)
    assert "grade 500 % on line" in run.stderr


@pytest.mark.parametrize("edit,needle", [
    (lambda c: c["ingest"].update(grid_hz=float("nan")), "config/config.yaml: key 'ingest.grid_hz': expected a finite number, got nan"),
    (lambda c: c.update(bogus_key=1), "config/config.yaml: key 'bogus_key': unknown key; allowed here: cycles, ddp, "),
    (lambda c: c["ddp"]["grid"].update(ds_mm=1), "config/config.yaml: key 'ddp.grid.ds_mm': unknown key; allowed here: "),
])
def test_dry_run_config_errors_are_one_line(repo, wf, edit, needle):
    _edit_config(repo, edit)
    dag = snake(wf, repo, "-n", "report")
    assert dag.returncode != 0
    out = dag.stdout + dag.stderr
    no_traceback(out)
    lines = error_lines(dag.stderr)
    assert len(lines) == 1 and lines[0].startswith(f"rigenergy: error: {needle}"), out[-3000:]
    assert len([ln for ln in dag.stderr.splitlines() if ln.strip()]) <= 3, dag.stderr  # no schema dump


# ============================================================================ a failing rule job

def test_failing_rule_shows_one_line_and_writes_nothing(repo, wf):
    _edit_config(repo, lambda c: c["ddp"]["cases"]["boomer"].update(max_trip_time_s=100))
    run = snake(wf, repo, "--cores", "1", "results/ddp/boomer/summary.json")
    assert run.returncode != 0
    out = run.stdout + run.stderr
    no_traceback(out)
    msg = "rigenergy: error: max_trip_time_s = 100.0 s cannot be met: the fastest feasible trip of vehicle 'boomer'"
    assert any(ln.startswith(msg) and "(rule ddp, log results/logs/ddp.log)" in ln for ln in out.splitlines())
    assert any(ln.startswith(f"failed: results/logs/ddp.log: {msg}") for ln in out.splitlines())  # onerror
    # the quiet default profile leaves Snakemake's own dump of the failed log out; with the full log
    # (--quiet host, README) show-failed-logs prints it
    loud = snake(wf, repo, "--cores", "1", "results/ddp/boomer/summary.json", "--quiet", "host")
    assert loud.returncode != 0 and "Logfile results/logs/ddp.log:" in loud.stdout + loud.stderr
    assert not (repo / "results/ddp/boomer").exists() or not list((repo / "results/ddp/boomer").iterdir())
    assert "Traceback" in (repo / "results/logs/ddp.log.traceback").read_text()


# ============================================================================ killed runs

TARGET = "results/ddp/test_vehicle_gears/summary.json"   # in the DDP job of every case (about 20 s)
CASE_DIR = "results/ddp/test_vehicle_gears"


def _outputs(repo: Path, wf) -> dict:
    return {p.name: wf.comparable(p) for p in sorted((repo / CASE_DIR).iterdir())}


def _jobs(repo: Path) -> list[int]:
    """Pids of the rule jobs of this copy (their scripts run from <repo>/.snakemake/scripts)."""
    found = []
    marker = str(repo / ".snakemake" / "scripts").encode()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if marker in (d / "cmdline").read_bytes():
                state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
                if state not in ("Z", "X"):
                    found.append(int(d.name))
        except OSError:
            continue
    return found


@pytest.fixture(scope="module")
def clean_case(shipped_build, wf):
    """The case's outputs from a clean, uninterrupted run in a copy of the repository with the same
    config (the session's ``shipped_build``: its `report` target includes TARGET and every output of
    the same DDP job, made by the same rule from the same inputs as a run of TARGET alone)."""
    return _outputs(shipped_build, wf)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs /proc to find the jobs")
@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_killed_long_rule_reruns_to_identical_results(repo, wf, clean_case, how):
    proc = subprocess.Popen([wf.snakemake, "--cores", "2", TARGET], cwd=repo, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    log = repo / "results/logs/ddp.log"
    deadline = time.time() + 120
    while not log.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.1)
    time.sleep(1.0)
    jobs = _jobs(repo)
    assert proc.poll() is None and jobs, "the run ended before it could be killed"
    if how == "SIGTERM":
        os.killpg(proc.pid, signal.SIGTERM)  # as `kill` or Ctrl-C: Snakemake and its jobs
    else:
        os.kill(proc.pid, signal.SIGKILL)    # Snakemake only, hard: its jobs must follow it
    proc.wait(timeout=120)
    deadline = time.time() + 20
    while _jobs(repo) and time.time() < deadline:
        time.sleep(0.2)
    assert not _jobs(repo), f"orphaned rule jobs after {how}: {_jobs(repo)}"
    assert not (repo / CASE_DIR).exists() or not (repo / CASE_DIR / "summary.json").exists()
    if how == "SIGKILL":
        wf.run_snakemake(repo, "--unlock")
    wf.run_snakemake(repo, "--cores", "2", TARGET)
    assert _outputs(repo, wf) == clean_case
