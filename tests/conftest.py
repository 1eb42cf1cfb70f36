"""Shared fixtures: repository paths, the shipped vehicles and cycles, synthetic test vehicles.

Helpers defined here are also exposed as fixtures (``loss_free``, ``trapezoid``) so that test
modules need not import this file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigenergy.cycle import Cycle, load_cycle
from rigenergy.params import Vehicle, load_vehicle, with_values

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
