"""Shared fixtures: repository paths, the shipped vehicles and cycles, synthetic test vehicles.

Helpers defined here are also exposed as fixtures (``loss_free``, ``trapezoid``) so that test
modules need not import this file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigenergy.simulation.cycle import Cycle, load_cycle
from rigenergy.parameters.vehicle import Vehicle, load_vehicle, with_values

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"
VEHICLES_DIR = CONFIG / "vehicles"
CYCLES_DIR = CONFIG / "cycles"

VEHICLE_NAMES = ("boomer", "test_vehicle", "arbitrary_vehicle")
CYCLE_FILES = ("boomer_ramp.yaml", "slope_route.yaml", "track_shuttle.csv")
G = 9.80665
KMH = 1.0 / 3.6


# ----------------------------------------------------------------------------- paths
@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def vehicles_dir() -> Path:
    return VEHICLES_DIR


@pytest.fixture(scope="session")
def cycles_dir() -> Path:
    return CYCLES_DIR


@pytest.fixture(scope="session")
def boomer_path() -> Path:
    return VEHICLES_DIR / "boomer.yaml"


@pytest.fixture(scope="session")
def boomer_text(boomer_path) -> str:
    """The real boomer.yaml text, the starting point for mutated (bad) files."""
    return boomer_path.read_text(encoding="utf-8")


# ----------------------------------------------------------------------------- vehicles
@pytest.fixture(scope="session")
def vehicles() -> dict[str, Vehicle]:
    return {name: load_vehicle(VEHICLES_DIR / f"{name}.yaml") for name in VEHICLE_NAMES}


@pytest.fixture(scope="session")
def boomer(vehicles) -> Vehicle:
    return vehicles["boomer"]


@pytest.fixture(scope="session")
def test_vehicle(vehicles) -> Vehicle:
    return vehicles["test_vehicle"]


@pytest.fixture(scope="session")
def arbitrary_vehicle(vehicles) -> Vehicle:
    return vehicles["arbitrary_vehicle"]


# ----------------------------------------------------------------------------- cycles
@pytest.fixture(scope="session")
def cycles() -> dict[str, Cycle]:
    return {name: load_cycle(CYCLES_DIR / name) for name in CYCLE_FILES}


@pytest.fixture(scope="session")
def boomer_ramp(cycles) -> Cycle:
    return cycles["boomer_ramp.yaml"]


@pytest.fixture(scope="session")
def slope_route(cycles) -> Cycle:
    return cycles["slope_route.yaml"]


@pytest.fixture(scope="session")
def track_shuttle(cycles) -> Cycle:
    return cycles["track_shuttle.csv"]


# ----------------------------------------------------------------------------- synthetic
LOSS_FREE = {
    # body: no air drag, no rolling resistance, no auxiliaries (tests override what they check)
    "drag_coefficient": 0.0,
    "rolling_resistance": 0.0,
    "aux_power_W": 0.0,
    # gear stages: ideal
    "driveline.gearbox.efficiency": 1.0,
    "driveline.gearbox.idle_loss_W_per_radps": 0.0,
    "driveline.gearbox.idle_loss_W_per_radps2": 0.0,
    "driveline.differential.efficiency": 1.0,
    "driveline.differential.idle_loss_W_per_radps": 0.0,
    "driveline.differential.idle_loss_W_per_radps2": 0.0,
    # transmission: no friction, no inertia
    "driveline.transmission.coulomb_friction_Nm": 0.0,
    "driveline.transmission.viscous_friction_Nms": 0.0,
    "driveline.transmission.inertia_kgm2": 0.0,
    # torque converter always locked (its slip is a loss the converter cannot avoid)
    "driveline.torque_converter.engage_speed_kmh": 0.0,
    "driveline.torque_converter.disengage_speed_kmh": 0.0,
    # motor and power electronics
    "motor.rotor_inertia_kgm2": 0.0,
    "motor.loss_model.copper_W_per_Nm2": 0.0,
    "motor.loss_model.iron_W_per_radps": 0.0,
    "motor.loss_model.windage_W_per_radps3": 0.0,
    "motor.loss_model.constant_W": 0.0,
    "inverter_efficiency": 1.0,
    "dcdc_efficiency": 1.0,
    # battery: (practically) no internal resistance
    "battery.resistance_scale": 1e-12,
}


def loss_free_vehicle(base: Vehicle, **overrides) -> Vehicle:
    """``base`` (a central-drive vehicle such as the boomer) with every loss removed.

    Keyword overrides use dotted names with ``__`` for the dots, e.g.
    ``loss_free_vehicle(boomer, rolling_resistance=0.03, motor__max_torque_Nm=5000.0)``.
    """
    values = dict(LOSS_FREE)
    values.update({k.replace("__", "."): v for k, v in overrides.items()})
    return with_values(base, values)


@pytest.fixture(scope="session")
def loss_free():
    return loss_free_vehicle


def trapezoid_cycle(speed_kmh: float, grade: float, cruise_s: float, accel_mps2: float = 0.25,
                    rate_Hz: float = 10.0, name: str = "trapezoid") -> Cycle:
    """Rest -> ramp at ``accel_mps2`` -> ``cruise_s`` at ``speed_kmh`` -> ramp -> rest, constant grade.

    The ramp time is chosen to land on the sample grid so that hand calculations are exact.
    """
    v = speed_kmh * KMH
    ramp = round(v / accel_mps2 * rate_Hz) / rate_Hz
    total = 2 * ramp + cruise_s
    t = np.arange(int(round(total * rate_Hz)) + 1) / rate_Hz
    speed = np.interp(t, [0.0, ramp, ramp + cruise_s, total], [0.0, v, v, 0.0])
    return Cycle(name, t, speed, np.full_like(t, float(grade)))


@pytest.fixture(scope="session")
def trapezoid():
    return trapezoid_cycle


# ----------------------------------------------------------------------------- workflow runs
# Helpers for the tests that run Snakemake in a copy of the repository, shared as the ``wf``
# fixture so that no test module imports another.

import json as _json
import os as _os
import re as _re
import shutil as _shutil
import signal as _signal
import subprocess as _subprocess
import sys as _sys
import threading as _threading
from types import SimpleNamespace as _Namespace

_IGNORE = _shutil.ignore_patterns("__pycache__", "*.egg-info", ".pytest_cache")
#: wall-clock keys of the summaries and the report's stage times, blanked before comparing builds
WALL_TIME_KEYS = {"runtime_s", "wall_time_s", "seconds"}
_TIMING = _re.compile(rb'<span class="timing">[^<]*</span>')


def _snakemake_exe() -> str | None:
    beside = Path(_sys.executable).parent / "snakemake"
    return str(beside) if beside.is_file() else _shutil.which("snakemake")


def run_snakemake(repo: Path, *args: str) -> str:
    """Snakemake in ``repo``; fails the test with the end of its output when it fails."""
    proc = _subprocess.run([_snakemake_exe(), *args], cwd=repo, env=_env(), capture_output=True, text=True, timeout=600)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"snakemake {' '.join(args)} failed ({proc.returncode}):\n{out[-6000:]}"
    return out


def copy_repository(dest: Path, extra: tuple[str, ...] = ()) -> Path:
    """A copy of what the workflow needs (Snakefile, workflow, config, src; plus ``extra``, e.g.
    ``("data", "profiles")`` for a run on the shipped logs)."""
    dest.mkdir(parents=True, exist_ok=True)
    _shutil.copy2(REPO / "Snakefile", dest / "Snakefile")
    for name in ("workflow", "config", "src", *extra):
        _shutil.copytree(REPO / name, dest / name, ignore=_IGNORE)
    return dest


def dry_run_jobs(repo: Path, *targets: str) -> list[tuple[str, list[str]]]:
    """(rule, outputs) of every job a dry run schedules."""
    # --quiet host: the job blocks this parses, which the default profile's quiet [rules, host] hides
    out = run_snakemake(repo, "--dry-run", "--cores", "1", "--quiet", "host", "--", *targets)
    jobs = []
    for line in out.splitlines():
        m = _re.match(r"^(?:local)?rule (\w+):$", line.strip())
        if m:
            jobs.append((m.group(1), []))
        elif jobs and line.strip().startswith("output:"):
            jobs[-1][1].extend(p.strip() for p in line.split(":", 1)[1].split(","))
    return jobs


def _drop_wall_times(obj):
    if isinstance(obj, dict):
        return {k: _drop_wall_times(v) for k, v in obj.items() if k not in WALL_TIME_KEYS}
    if isinstance(obj, list):
        return [_drop_wall_times(v) for v in obj]
    return obj


def comparable(path: Path) -> bytes:
    """File bytes; wall-clock times (the report's stage times, runtime keys of summaries) blanked."""
    data = path.read_bytes()
    if path.suffix == ".html":
        return _TIMING.sub(b'<span class="timing"></span>', data)
    if path.suffix == ".json":
        return _json.dumps(_drop_wall_times(_json.loads(data)), sort_keys=True).encode()
    return data


def _env() -> dict:
    return dict(_os.environ, PATH=f"{Path(_sys.executable).parent}{_os.pathsep}{_os.environ.get('PATH', '')}")


class _BackgroundBuilds:
    """Workflow builds (a repository copy, then one Snakemake command in it) that the collected tests
    need, run one after another in a background thread from the start of the session, so that they
    overlap the unit tests (which use one core most of the time) instead of running after them.

    A build is named by a spec ``(name, prepare, args)``: ``prepare(base_dir, wf)`` makes the copy
    and returns it, ``args`` are Snakemake's arguments. :meth:`result` waits for the build (queueing
    it first if the session did not start it) and fails the test, as :func:`run_snakemake` does,
    with the end of Snakemake's output when the command failed. The build is the same command in
    the same kind of copy as before; only its start is earlier. It starts at nice 10, so that it takes
    the cores the tests leave idle rather than slowing them down; as soon as a test waits for a build,
    the running one goes back to the normal priority (where the user may raise it: as root) and the
    next ones start at it."""

    def __init__(self):
        self._cv = _threading.Condition()
        self._queue: list = []
        self._state: dict = {}    # name -> None (queued or running) or (repo, returncode, output)
        self._proc = None
        self._thread = None
        self._closed = False
        self._waiting = 0
        self._basetemp = None
        self.config = None

    def queue(self, spec) -> None:
        name = spec[0]
        if self._basetemp is None and _threading.current_thread() is _threading.main_thread():
            self._basetemp = self.base_dir()
        with self._cv:
            if name in self._state or self._closed:
                return
            self._state[name] = None
            self._queue.append(spec)
            if self._thread is None:
                self._thread = _threading.Thread(target=self._work, name="rigenergy-builds", daemon=True)
                self._thread.start()
            self._cv.notify_all()

    def result(self, name: str, prepare, args) -> Path:
        self.queue((name, prepare, tuple(args)))
        with self._cv:
            self._waiting += 1
            self._normal_priority()
            while name in self._state and self._state[name] is None and not self._closed:
                self._cv.wait()
                self._normal_priority()
            self._waiting -= 1
            if self._state.get(name) is None:
                pytest.fail(f"build {name}: the session's builds were stopped")
            repo, code, out = self._state[name]
        assert code == 0, f"snakemake {' '.join(args)} failed ({code}):\n{out[-6000:]}"
        return repo

    def _normal_priority(self) -> None:
        proc = self._proc
        if proc is not None and proc.poll() is None:
            try:
                _os.setpriority(_os.PRIO_PGRP, proc.pid, 0)
            except OSError:  # not allowed to lower the niceness again (not root): the build goes on at 10
                pass

    def base_dir(self) -> Path | None:
        """The session's pytest base temporary directory (made here, in the main thread), or None."""
        factory = getattr(self.config, "_tmp_path_factory", None)
        return factory.getbasetemp() if factory is not None else None

    def _base(self, name: str) -> Path:
        import tempfile  # mkdtemp, not the factory's mktemp: the tests' own tmp_path calls run meanwhile

        return Path(tempfile.mkdtemp(prefix=f"{name}-", dir=self._basetemp))

    def _work(self) -> None:
        helpers = _helpers()
        while True:
            with self._cv:
                while not self._queue and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                name, prepare, args = self._queue.pop(0)
            repo, code, out = None, -1, ""
            try:
                repo = prepare(self._base(name), helpers)
                with self._cv:
                    if self._closed:
                        return
                    nice = [] if self._waiting or not _shutil.which("nice") else ["nice", "-n", "10"]
                    self._proc = _subprocess.Popen([*nice, _snakemake_exe(), *args], cwd=repo, env=_env(), text=True,
                                                   stdout=_subprocess.PIPE, stderr=_subprocess.STDOUT,
                                                   process_group=0)  # own group, the session's (autogroup) share
                try:
                    out, _ = self._proc.communicate(timeout=1800)
                except _subprocess.TimeoutExpired:
                    _os.killpg(self._proc.pid, _signal.SIGTERM)
                    out, _ = self._proc.communicate()
                    out += "\n(background build: no end after 1800 s)"
                code = self._proc.returncode
            except Exception as exc:  # the copy failed: the test that waits for it reports this
                out = f"{out}\n(background build {name}: {type(exc).__name__}: {exc})"
            with self._cv:
                self._proc = None
                self._state[name] = (repo, code, out)
                self._cv.notify_all()

    def close(self) -> None:
        """Stop the builds (the session ends): the running one's process group gets SIGTERM."""
        with self._cv:
            self._closed = True
            proc = self._proc
            self._cv.notify_all()
        if proc is not None and proc.poll() is None:
            try:
                _os.killpg(proc.pid, _signal.SIGTERM)
            except OSError:
                pass


_BUILDS = _BackgroundBuilds()


def _helpers() -> _Namespace:
    return _Namespace(snakemake=_snakemake_exe(), run_snakemake=run_snakemake, copy_repository=copy_repository,
                      dry_run_jobs=dry_run_jobs, comparable=comparable, build=_BUILDS.result)


@pytest.fixture(scope="session")
def wf():
    """The workflow helpers; skips the test where Snakemake (the "workflow" extra) is missing.
    ``wf.build(name, prepare, args)`` is a (background) build (:class:`_BackgroundBuilds`)."""
    exe = _snakemake_exe()
    if exe is None:  # pragma: no cover - the "workflow" extra is not installed
        pytest.skip("snakemake is not installed")
    return _helpers()


def _prepare_shipped(base: Path, wf) -> Path:
    return wf.copy_repository(base / "repo", extra=("data", "profiles"))


#: fixture name -> build spec of the builds defined here; a test module may define its own
#: ``BACKGROUND_BUILDS`` (its module-scoped fixtures that call ``wf.build`` with the spec)
BACKGROUND_BUILDS = {"shipped_build": ("shipped_build", _prepare_shipped, ("--cores", "2", "report"))}


@pytest.fixture(scope="session")
def shipped_build(wf) -> Path:
    """A copy of the repository with the shipped logs and profiles (``data``, ``profiles``) and the
    shipped config, in which ``snakemake --cores 2 report`` has run: built once per session for the
    tests that only read it (the browser test's report, test_workflow's report and notebook, the
    faults tests' clean DDP outputs). Tests that edit or rebuild a build make their own copy."""
    return wf.build(*BACKGROUND_BUILDS["shipped_build"])


def pytest_configure(config):
    _BUILDS.config = config


def pytest_collection_finish(session):
    """Start the builds that the collected (selected) tests need, in the order of the tests."""
    if _snakemake_exe() is None or session.config.getoption("collectonly", False):
        return
    for item in session.items:
        specs = dict(BACKGROUND_BUILDS)
        specs.update(getattr(getattr(item, "module", None), "BACKGROUND_BUILDS", None) or {})
        for fixture, spec in specs.items():
            if fixture in getattr(item, "fixturenames", ()):
                _BUILDS.queue(spec)


def pytest_unconfigure(config):
    _BUILDS.close()


def pytest_collection_modifyitems(config, items):
    """Tests under tests/workflow run Snakemake: marked ``workflow`` (and ``slow`` where their
    module says so); the rest are ``unit``."""
    for item in items:
        kind = "workflow" if "workflow" in Path(str(item.fspath)).parts[-2:-1] else "unit"
        item.add_marker(getattr(pytest.mark, kind))
