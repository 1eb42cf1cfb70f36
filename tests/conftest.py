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
import subprocess as _subprocess
import sys as _sys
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
    env = dict(_os.environ, PATH=f"{Path(_sys.executable).parent}{_os.pathsep}{_os.environ.get('PATH', '')}")
    proc = _subprocess.run([_snakemake_exe(), *args], cwd=repo, env=env, capture_output=True, text=True, timeout=600)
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


@pytest.fixture(scope="session")
def wf():
    """The workflow helpers; skips the test where Snakemake (the "workflow" extra) is missing."""
    exe = _snakemake_exe()
    if exe is None:  # pragma: no cover - the "workflow" extra is not installed
        pytest.skip("snakemake is not installed")
    return _Namespace(snakemake=exe, run_snakemake=run_snakemake, copy_repository=copy_repository,
                      dry_run_jobs=dry_run_jobs, comparable=comparable)


@pytest.fixture(scope="session")
def shipped_build(tmp_path_factory, wf) -> Path:
    """A copy of the repository with the shipped logs and profiles (``data``, ``profiles``) and the
    shipped config, in which ``snakemake --cores 2 report`` has run: built once per session for the
    tests that only read it (the browser test's report, the faults tests' clean DDP outputs).
    Tests that edit or rebuild a build make their own copy."""
    repo = copy_repository(tmp_path_factory.mktemp("shipped_build") / "repo", extra=("data", "profiles"))
    run_snakemake(repo, "--cores", "2", "report")
    return repo


def pytest_collection_modifyitems(config, items):
    """Tests under tests/workflow run Snakemake: marked ``workflow`` (and ``slow`` where their
    module says so); the rest are ``unit``."""
    for item in items:
        kind = "workflow" if "workflow" in Path(str(item.fspath)).parts[-2:-1] else "unit"
        item.add_marker(getattr(pytest.mark, kind))
