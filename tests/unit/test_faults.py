"""Fault injection (issue 14, docs/reliability.md): every fault ends in ONE line naming the file,
key, time or limit, exit status 2 (or a non-zero job), no traceback on the console and nothing
half-written. The Snakemake cases are in tests/workflow/test_faults_workflow.py.

1. rule jobs (rigenergy.io.rule.start): one line, exit 2, traceback beside the log; a bug keeps
   its traceback in the log; SIGTERM cleans up; a job dies with its parent (SIGKILL of Snakemake)
2. the DDP's infeasible route names the section (no crash inside its own message)
3. trace-miss policy (qss, dynamic, the sweep): refused by default, accepted on request
4. cycle CSVs: a 500 % grade and a header-only file
5. I/O: OSError on the command line (a file in the way, a read-only and a full file system),
   paired outputs as one unit, a truncated MF4 without asammdf's noise
6. plausibility between channels at ingest (swapped headers) and what it must still accept
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import ingest_helpers as h
from conftest import REPO, trapezoid_cycle
from rigenergy.cli import main
from rigenergy.errors import ConfigError, TraceMissError
from rigenergy.io.files import atomic_paths, write_json, write_text
from rigenergy.parameters.vehicle import load_vehicle, with_values
from rigenergy.simulation.cycle import load_cycle, load_route
from rigenergy.simulation.run import simulate
from rigenergy.simulation.trace import TracePolicy, check_trace
from rigenergy.study.ddp.options import DDPOptions, RouteInfeasibleError
from rigenergy.study.ddp.stage import optimise_files
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.logfile import IngestError, read_log
from rigenergy.study.sweep.point import sweep_point

BOOMER = REPO / "config/vehicles/boomer.yaml"
TEST_VEHICLE = REPO / "config/vehicles/test_vehicle.yaml"
RAMP = REPO / "config/cycles/boomer_ramp.yaml"
SLOPE = REPO / "config/cycles/slope_route.yaml"
SRC = REPO / "src"


def one_line(err: str) -> str:
    """The console's stderr holds exactly one line and no traceback; returns it."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def weak_boomer(tmp_path: Path, torque_Nm: float = 50.0) -> Path:
    text = BOOMER.read_text(encoding="utf-8").replace("max_torque_Nm: 600", f"max_torque_Nm: {torque_Nm:g}")
    assert f"max_torque_Nm: {torque_Nm:g}" in text
    path = tmp_path / "weak.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def segments_cycle(tmp_path: Path, name: str, speed_kmh: float, grade_pct: float, duration_s: float = 120.0,
                   accel: float = 0.25) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(f"""\
        name: {name}
        sample_rate_Hz: 10
        segments:
          - {{speed_kmh: {speed_kmh}, duration_s: {duration_s}, grade_pct: {grade_pct}, accel_mps2: {accel}}}
          - {{speed_kmh: 0.0, duration_s: {duration_s}, grade_pct: {grade_pct}, accel_mps2: {accel}}}
        """), encoding="utf-8")
    return path


# ============================================================================ 1. rule jobs

JOB = """
import os, sys, time
from types import SimpleNamespace
sys.path.insert(0, {src!r})
from rigenergy.io.rule import start
log = start(SimpleNamespace(log=[{log!r}], rule="demo"))
log.info("working")
kind = {kind!r}
if kind == "config":
    from rigenergy.errors import ConfigError
    raise ConfigError("config/vehicles/x.yaml", "expected a number > 0, got -1", key="mass_kg")
if kind == "oserror":
    open("/nonexistent-dir/out.json", "w")
if kind == "bug":
    raise ValueError("a bug")
if kind == "sleep":
    from rigenergy.io.files import atomic_path
    with atomic_path({out!r}) as tmp:
        tmp.write_text("partial")
        print("ready", flush=True)
        time.sleep(60)
if kind == "child":
    print(os.getpid(), flush=True)
    time.sleep(60)
if kind == "finaliser":
    import signal
    class Victim:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs here, inside the finaliser
                pass
    Victim()  # collected at once
    for _ in range(100):
        time.sleep(0.01)
    print("survived", flush=True)
if kind == "swallow":
    import rigenergy.io.rule as rule
    rule.TERMINATE_GRACE_S = 0.5
    print("ready", flush=True)
    try:
        time.sleep(60)
    except SystemExit:  # code that swallows the exit
        pass
    time.sleep(60)
    print("survived", flush=True)
"""


THREADS_JOB = """
import os, sys
from types import SimpleNamespace
sys.path.insert(0, {src!r})
if {early_numba!r}:
    import numba
from rigenergy.io.rule import start
start(SimpleNamespace(log=[{log!r}], rule="demo", threads={threads!r}))
import numba
from rigenergy.numerics import worker
print(numba.get_num_threads(), worker.available())
"""


@pytest.mark.parametrize("early_numba", [False, True])
@pytest.mark.parametrize("threads", [1, 2])
def test_rule_job_computes_on_the_threads_of_its_rule(tmp_path, threads, early_numba):
    """numba's parallel kernels use the rule's threads (numba imported before start or after), and a
    job of one thread does not start the QSS helper thread."""
    script = tmp_path / "job.py"
    script.write_text(THREADS_JOB.format(src=str(SRC), log=str(tmp_path / "job.log"), threads=threads,
                                         early_numba=early_numba))
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_NUM_THREADS", "RIGENERGY_THREADS")}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, env=env,
                         check=True).stdout.split()
    assert out[0] == str(min(threads, os.cpu_count() or 1))
    if threads == 1:
        assert out[1] == "False"


def run_job(tmp_path, kind):
    log = tmp_path / "job.log"
    script = tmp_path / "job.py"
    script.write_text(JOB.format(src=str(SRC), log=str(log), kind=kind, out=str(tmp_path / "out.txt")))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    return proc, log


@pytest.mark.parametrize("kind,status,needle", [
    ("config", 2, "config/vehicles/x.yaml: key 'mass_kg': expected a number > 0, got -1"),
    ("oserror", 2, "/nonexistent-dir/out.json: [Errno 2] No such file or directory"),
])
def test_rule_job_error_is_one_line_on_the_console_and_last_in_the_log(tmp_path, kind, status, needle):
    proc, log = run_job(tmp_path, kind)
    assert proc.returncode == status
    line = one_line(proc.stderr)
    assert line.startswith(f"rigenergy: error: {needle}") and "(rule demo, log" in line
    text = log.read_text()
    assert text.splitlines()[0] == "INFO working"
    assert text.splitlines()[-1] == f"rigenergy: error: {needle}"
    assert "Traceback" not in text  # the default profile shows failed logs on the console
    assert "Traceback" in Path(f"{log}.traceback").read_text()


def test_rule_job_bug_keeps_its_traceback_in_the_log(tmp_path):
    proc, log = run_job(tmp_path, "bug")
    assert proc.returncode == 1
    assert one_line(proc.stderr).startswith("rigenergy: error: internal error: ValueError: a bug")
    text = log.read_text()
    assert "Traceback" in text and text.splitlines()[-1] == "rigenergy: error: internal error: ValueError: a bug"


def test_rule_job_sigterm_removes_its_temporaries(tmp_path):
    script = tmp_path / "job.py"
    script.write_text(JOB.format(src=str(SRC), log=str(tmp_path / "job.log"), kind="sleep", out=str(tmp_path / "out.txt")))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    assert list(tmp_path.glob(".out.txt.*"))  # the temporary exists while the job writes
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    assert not list(tmp_path.glob(".out.txt.*")) and not (tmp_path / "out.txt").exists()


def test_rule_job_sigterm_inside_a_finaliser_still_ends_the_job(tmp_path):
    """The handler's SystemExit raised inside a ``__del__`` is dropped by Python ("Exception ignored
    in"); the job must end all the same (a DDP job killed with Snakemake had run on to its end)."""
    proc, log = run_job(tmp_path, "finaliser")
    assert proc.returncode == 128 + signal.SIGTERM, (proc.stdout, log.read_text())
    assert "survived" not in proc.stdout


def test_rule_job_that_swallows_the_sigterm_exit_ends_after_the_grace_period(tmp_path):
    """The backstop: a job whose code catches the SystemExit of SIGTERM and runs on is ended
    TERMINATE_GRACE_S later (0.5 s here) with the SIGTERM status."""
    script = tmp_path / "job.py"
    script.write_text(JOB.format(src=str(SRC), log=str(tmp_path / "job.log"), kind="swallow", out=""))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    assert "survived" not in proc.stdout.read()


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux only")
def test_rule_job_dies_with_its_parent(tmp_path):
    """A parent (as Snakemake) starts a job and is killed with SIGKILL: the job follows it."""
    job = tmp_path / "job.py"
    job.write_text(JOB.format(src=str(SRC), log=str(tmp_path / "job.log"), kind="child", out=""))
    parent = tmp_path / "parent.py"
    parent.write_text(textwrap.dedent(f"""
        import subprocess, sys, time
        child = subprocess.Popen([sys.executable, {str(job)!r}], stdout=subprocess.PIPE, text=True)
        print(child.stdout.readline().strip(), flush=True)
        time.sleep(60)
        """))
    proc = subprocess.Popen([sys.executable, str(parent)], stdout=subprocess.PIPE, text=True)
    child = int(proc.stdout.readline())
    assert _alive(child)
    proc.kill()
    proc.wait(timeout=10)
    deadline = time.time() + 10
    while _alive(child) and time.time() < deadline:
        time.sleep(0.1)
    assert not _alive(child), "the job outlived its killed parent"


# ============================================================================ 2. DDP infeasible route

def test_ddp_too_weak_motor_names_the_section(tmp_path):
    opts = DDPOptions(ds_m=4.0, n_speeds=60)
    with pytest.raises(RouteInfeasibleError) as info:
        optimise_files(weak_boomer(tmp_path), SLOPE, opts)
    msg = str(info.value)
    assert "section route.0 (0-400 m, grade +14.0 %) cannot be driven" in msg
    assert "needs" in msg and "N*m at the motor, which gives at most 50 N*m" in msg


def test_ddp_cli_too_weak_motor_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "ddp"
    rc = main(["ddp", "--vehicle", str(weak_boomer(tmp_path)), "--route", str(SLOPE), "--out", str(out),
               "--ds-m", "4", "--n-speeds", "60"])
    assert rc == 2
    assert "cannot be driven" in one_line(capsys.readouterr().err)
    assert not out.exists()


# ============================================================================ 3. trace-miss policy

def test_shipped_runs_follow_their_cycles(boomer, boomer_ramp, track_shuttle, test_vehicle):
    for vehicle, cycle, mode in ((boomer, boomer_ramp, "qss"), (boomer, boomer_ramp, "dynamic"),
                                 (test_vehicle, track_shuttle, "qss"), (test_vehicle, track_shuttle, "dynamic")):
        assert check_trace(simulate(vehicle, cycle, mode)) is None, (vehicle.name, cycle.name, mode)


def test_qss_torque_beyond_the_envelope_is_refused_naming_time_demand_and_motor(tmp_path, boomer):
    cycle = load_cycle(segments_cycle(tmp_path, "g40", 5.0, 40.0))
    with pytest.raises(TraceMissError) as info:
        check_trace(simulate(boomer, cycle, "qss"))
    msg = str(info.value)
    assert "vehicle 'boomer' cannot follow cycle 'g40' (qss): from t = " in msg
    assert "the motor torque demand exceeds its envelope" in msg and "the envelope gives 600 N*m" in msg
    assert "tolerance 2 % for 1 s" in msg and "--accept-trace-miss" in msg


def test_qss_motor_speed_beyond_its_maximum_is_refused(boomer):
    fast = trapezoid_cycle(40.0, 0.0, 30.0, accel_mps2=0.5)  # 40 km/h: beyond the boomer's 3000 rpm
    with pytest.raises(TraceMissError, match="motor speed demand exceeds its maximum: .* rpm needed"):
        check_trace(simulate(with_values(boomer, {"aux_power_W": 0.0}), fast, "qss"))


def test_dynamic_weak_motor_and_1000_kmh_are_refused(tmp_path, boomer):
    weak = load_vehicle(weak_boomer(tmp_path))
    ramp = load_cycle(segments_cycle(tmp_path, "ramp", 5.0, 14.0, duration_s=60))
    with pytest.raises(TraceMissError) as info:
        check_trace(simulate(weak, ramp, "dynamic"))
    assert "drives 0.0 km/h where the cycle asks for 5.0 km/h: the motor gives its envelope's 50 N*m" in str(info.value)
    fast = load_cycle(segments_cycle(tmp_path, "v1000", 1000.0, 0.0, duration_s=150, accel=2.0))
    with pytest.raises(TraceMissError, match="the motor runs at its maximum speed 3000 rpm"):
        check_trace(simulate(boomer, fast, "dynamic"))


def test_tolerance_a_short_miss_passes(tmp_path, boomer):
    cycle = load_cycle(segments_cycle(tmp_path, "g40", 5.0, 40.0))
    result = simulate(boomer, cycle, "qss")
    assert check_trace(result, TracePolicy(time_tolerance_s=1e6)) is None
    assert check_trace(result, TracePolicy(torque_tolerance=10.0)) is None


def test_cli_accept_trace_miss_reports_the_shortfall(tmp_path, capsys):
    weak, ramp = weak_boomer(tmp_path), segments_cycle(tmp_path, "ramp", 5.0, 14.0, duration_s=60)
    rc = main(["simulate", "--vehicle", str(weak), "--cycle", str(ramp), "--mode", "dynamic"])
    assert rc == 2 and "cannot follow cycle 'ramp' (dynamic)" in one_line(capsys.readouterr().err)
    rc = main(["simulate", "--vehicle", str(weak), "--cycle", str(ramp), "--mode", "dynamic", "--accept-trace-miss"])
    captured = capsys.readouterr()
    assert rc == 0 and one_line(captured.err).startswith("rigenergy: warning: trace miss accepted: ")
    miss = json.loads(captured.out)["trace_miss"]
    assert miss["accepted"] and miss["limit"] == "motor torque" and miss["distance_shortfall_m"] > 50


def test_sweep_point_records_a_trace_miss_as_infeasible_or_reports_it(tmp_path):
    cycle = segments_cycle(tmp_path, "g40", 5.0, 40.0)
    point = sweep_point(BOOMER, cycle, "central", 0, {}, 1)
    assert "cannot follow cycle 'g40' (qss)" in point["infeasible"]
    point = sweep_point(BOOMER, cycle, "central", 0, {}, 1, trace={"accept_miss": True})
    assert point["infeasible"] is None and point["summary"]["trace_miss"]["limit"] == "motor torque"


# ============================================================================ 4. cycle CSVs

def test_csv_cycle_and_route_refuse_a_500_pct_grade(tmp_path):
    cyc = tmp_path / "steep.csv"
    cyc.write_text("time_s,speed_kmh,grade_pct\n0,0,5\n1,2,500\n2,3,5\n")
    with pytest.raises(ConfigError, match=r"key 'grade_pct': grade 500 % on line 3 is out of range; expected -100 to 100 %"):
        load_cycle(cyc)
    route = tmp_path / "route.csv"
    route.write_text("distance_m,grade_pct\n100,5\n200,-500\n")
    with pytest.raises(ConfigError, match=r"grade -500 % on line 3 is out of range"):
        load_route(route)


@pytest.mark.parametrize("body,rows", [("", 0), ("0,0,0\n", 1)])
def test_header_only_csv_cycle_is_a_config_error(tmp_path, capsys, body, rows):
    cyc = tmp_path / "empty.csv"
    cyc.write_text("time_s,speed_kmh,grade_pct\n" + body)
    with pytest.raises(ConfigError, match=f"the cycle has {rows} data rows?; expected at least two rows"):
        load_cycle(cyc)
    assert main(["simulate", "--vehicle", str(BOOMER), "--cycle", str(cyc)]) == 2
    one_line(capsys.readouterr().err)


# ============================================================================ 5. I/O faults

def test_cli_output_under_a_file_is_one_line_naming_the_path(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    rc = main(["simulate", "--vehicle", str(BOOMER), "--cycle", str(RAMP), "--out", str(blocker / "series.csv")])
    assert rc == 2
    assert one_line(capsys.readouterr().err) == f"rigenergy: error: {blocker}: [Errno 17] is a file, expected a directory"


def _mount_tmpfs(path: Path, options: str) -> None:
    path.mkdir()
    if not sys.platform.startswith("linux") or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root on Linux")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"this machine does not allow a tmpfs mount: {proc.stderr.strip()}")


@pytest.fixture
def tmpfs(tmp_path):
    mounted = []

    def make(name: str, options: str) -> Path:
        path = tmp_path / name
        _mount_tmpfs(path, options)
        mounted.append(path)
        return path

    yield make
    for path in mounted:
        subprocess.run(["umount", str(path)], capture_output=True)


def test_full_disk_leaves_no_half_pair(tmpfs, capsys):
    disk = tmpfs("disk", "size=64k")
    # leave room for the trajectory (about 20 kB) but not for the summary beside it
    (disk / "filler").write_bytes(b"\0" * 45056)
    out = disk / "ddp"
    rc = main(["ddp", "--vehicle", str(BOOMER), "--route", str(SLOPE), "--out", str(out), "--ds-m", "4",
               "--n-speeds", "100"])
    assert rc == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"rigenergy: error: {out}/") and line.endswith("[Errno 28] No space left on device")
    assert not out.exists() or not list(out.iterdir())  # neither file, and no temporaries


def test_read_only_file_system_is_one_line(tmpfs, capsys):
    ro = tmpfs("ro", "ro,size=64k")
    rc = main(["simulate", "--vehicle", str(BOOMER), "--cycle", str(RAMP), "--out", str(ro / "series.csv")])
    assert rc == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"rigenergy: error: {ro}") and "Read-only file system" in line


def test_atomic_paths_writes_a_pair_as_one_unit(tmp_path):
    a, b = tmp_path / "trajectory.csv", tmp_path / "summary.json"
    with atomic_paths(a, b) as (ta, tb):
        write_text(ta, "old a\n")
        write_json(tb, {"old": True})
    with pytest.raises(OSError):
        with atomic_paths(a, b) as (ta, tb):
            write_text(ta, "new a\n")
            raise OSError(28, "No space left on device")
    assert a.read_text() == "old a\n" and json.loads(b.read_text()) == {"old": True}  # the old pair, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json", "trajectory.csv"]  # no temporaries
    with pytest.raises(FileNotFoundError, match="nothing was written"):
        with atomic_paths(a, b) as (ta, tb):
            write_text(ta, "only one\n")
    assert a.read_text() == "old a\n"


def test_truncated_mf4_is_one_line_without_asammdf_noise(tmp_path, capfd):
    pytest.importorskip("asammdf")
    good = h.write_mf4(tmp_path / "good.mf4", h.make_signals(duration_s=20.0))
    data = good.read_bytes()
    bad = tmp_path / "cut.mf4"
    bad.write_bytes(data[: len(data) // 2])
    capfd.readouterr()
    with pytest.raises(IngestError, match="not a readable MDF4 file"):
        read_log(bad)
    import gc

    gc.collect()
    err = capfd.readouterr().err
    assert "Exception ignored" not in err and "MDF4.__del__" not in err, err


# ============================================================================ 6. plausibility between channels

@pytest.fixture(scope="module")
def tv():
    return load_vehicle(TEST_VEHICLE)


def _swap_header(src: Path, dest: Path, a: str, b: str) -> Path:
    text = src.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    i = next(k for k, ln in enumerate(lines) if ln.startswith("time_s,"))
    lines[i] = lines[i].replace(a, "@@").replace(b, a).replace("@@", b)
    dest.write_text("".join(lines), encoding="utf-8")
    return dest


@pytest.mark.parametrize("a,b,needle", [
    ("motor_torque_Nm", "battery_current_A", "columns 'battery_current_A', 'motor_torque_Nm': pack power"),
    ("battery_temp_C", "ambient_temp_C", "columns 'battery_temp_C', 'ambient_temp_C': the pack is"),
])
def test_swapped_headers_are_refused(tmp_path, tv, a, b, needle):
    path = _swap_header(REPO / "data/raw/tv-track-01.csv", tmp_path / "swapped.csv", a, b)
    with pytest.raises(IngestError) as info:
        clean_log(read_log(path), tv)
    msg = str(info.value)
    assert msg.startswith(f"{path}: {needle}") and "swapped" in msg and "\n" not in msg


def test_shipped_logs_pass_the_channel_checks(tv):
    for name in ("tv-battery-01", "tv-track-01", "tv-ramp-01", "tv-track-02"):
        clean_log(read_log(REPO / f"data/raw/{name}.csv"), tv)


def test_bench_log_with_idle_motor_is_accepted(tmp_path, tv):
    """A battery bench log: the motor stands still, a cycler drives the current, the pack is
    colder than the room (cold-soaked): no driving samples, so no channel check applies."""
    cols = h.make_signals(duration_s=120.0)
    n = len(cols["time_s"])
    cols["vehicle_speed_kmh"] = np.zeros(n)
    cols["motor_speed_rpm"] = np.zeros(n)
    cols["motor_torque_Nm"] = np.zeros(n)
    if "wheel_speed_rpm" in cols:
        cols["wheel_speed_rpm"] = np.zeros(n)
    cols["battery_current_A"] = 60.0 * np.sign(np.sin(np.arange(n) / 50.0))
    cols["battery_temp_C"] = np.full(n, 2.0)
    cols["ambient_temp_C"] = np.full(n, 20.0)
    clean_log(read_log(h.write_csv(tmp_path / "bench.csv", cols)), tv)


def test_current_logged_with_charge_positive_is_refused(tmp_path, tv):
    cols = read_log(REPO / "data/raw/tv-track-01.csv").frame
    cols = {c: cols[c].to_numpy() for c in cols.columns}
    cols["battery_current_A"] = -cols["battery_current_A"]
    with pytest.raises(IngestError, match="the pack current is negative .* while the motor drives"):
        clean_log(read_log(h.write_csv(tmp_path / "neg.csv", cols)), tv)
