"""Dynamic (forward) model: agreement with the quasi-static model, ledger, batching, behaviour."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigenergy.simulation.cycle import Cycle, load_cycle
from rigenergy.simulation.dynamic import simulate_dynamic
from rigenergy.errors import SimulationError
from rigenergy.simulation.ledger import ledger, summarise
from rigenergy.parameters.vehicle import batched, load_vehicle, with_values
from rigenergy.simulation.qss import simulate_qss

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def boomer():
    return load_vehicle(ROOT / "config/vehicles/boomer.yaml")


@pytest.fixture(scope="module")
def ramp():
    return load_cycle(ROOT / "config/cycles/boomer_ramp.yaml")


@pytest.fixture(scope="module")
def boomer_dynamic(boomer, ramp):
    return simulate_dynamic(boomer, ramp)


def test_dynamic_agrees_with_qss_on_smooth_cycle(boomer, ramp, boomer_dynamic):
    # the two agree to 0.05 % on the duty (measured); 0.2 % is held, so that a loss one model drops
    # fails: the DC-DC loss is 0.8 % of the duty energy, the gear idle loss 0.7 %
    d = summarise(boomer_dynamic)
    q = summarise(simulate_qss(boomer, ramp))
    assert abs(d["battery_energy_kWh"] / q["battery_energy_kWh"] - 1.0) < 2e-3
    assert q["losses_kWh"]["dcdc"] > 2 * 2e-3 * q["battery_energy_kWh"]          # the bound would catch it
    assert d["losses_kWh"]["dcdc"] == pytest.approx(q["losses_kWh"]["dcdc"], rel=2e-3)
    assert d["losses_kWh"]["gearbox"] == pytest.approx(q["losses_kWh"]["gearbox"], rel=1e-2)


def test_lockup_speed_jump_is_booked_on_the_vehicle_not_the_driveline(boomer, boomer_dynamic):
    # engagement conserves angular momentum: the vehicle speeds up a little, the pump side slows;
    # each side's kinetic energy change goes to its own inertia term and the difference to the
    # clutch, so over a rest-to-rest cycle both inertia terms are (nearly) zero -- before the fix
    # the vehicle's jump was booked as driveline inertia: -2.13 Wh vehicle, +2.09 Wh driveline
    d = summarise(boomer_dynamic)
    t = d["energy_terms_kWh"]
    for k in ("inertia", "wheel_inertia", "driveline_inertia"):
        assert abs(t[k]) < 2e-5 * t["grade"], k                  # 0.3 Wh of 15.9 kWh
    # the clutch loss of five engagements, momentum conserved: 0.26 Wh. The thesis' (2.35) reading,
    # E_c = 1/2 Theta_v w^2 (everything after the converter from rest to the engagement speed), gives
    # 1/2 (m + 4 J_w / r^2) v_eng^2 = 1/2 x 13 440 kg x (4 km/h)^2 = 2.30 Wh per engagement, 11.5 Wh
    assert d["losses_kWh"]["clutch"] * 1e3 == pytest.approx(0.26, abs=0.05)
    m_eq = boomer.mass_kg + 4 * boomer.wheel_inertia_kgm2 / boomer.wheel_radius_m**2
    assert 0.5 * m_eq * (4 / 3.6) ** 2 / 3600 == pytest.approx(2.30, abs=0.01)


def test_open_converter_downhill_qss_and_dynamic_differ_by_the_spin_losses(boomer):
    # below the 4 km/h engagement speed on -14 %: neither model regenerates; QSS keeps the motor side
    # spinning on battery power (no torque back through the open converter), the dynamic model lets
    # the converter, as a fluid coupling, drive the pump from the wheels, so gravity pays the motor's
    # speed losses and the transmission friction. Measured over 120 s at 3 km/h: 28.7 Wh (11 %).
    c = _downhill(speed_mps=3.0 / 3.6, duration_s=120.0)
    q, d = summarise(simulate_qss(boomer, c)), summarise(simulate_dynamic(boomer, c))
    assert q["regenerated_kWh"] == pytest.approx(0.0, abs=1e-9) and d["regenerated_kWh"] == pytest.approx(0.0, abs=1e-9)
    saved = q["battery_energy_kWh"] - d["battery_energy_kWh"]
    assert saved == pytest.approx(0.0287, abs=0.002)
    # what the battery saves is what the QSS sends to the friction brakes in excess
    assert q["losses_kWh"]["brakes"] - d["losses_kWh"]["brakes"] == pytest.approx(saved, rel=0.15)


@pytest.mark.parametrize("vehicle_file", ["test_vehicle.yaml", "arbitrary_vehicle.yaml"])
@pytest.mark.parametrize("cycle_file", ["slope_route.yaml", "track_shuttle.csv"])
def test_dynamic_agrees_with_qss_other_vehicles(vehicle_file, cycle_file):
    v = load_vehicle(ROOT / "config/vehicles" / vehicle_file)
    c = load_cycle(ROOT / "config/cycles" / cycle_file)
    e_dyn = summarise(simulate_dynamic(v, c))["battery_energy_kWh"]
    e_qss = summarise(simulate_qss(v, c))["battery_energy_kWh"]
    assert abs(e_dyn / e_qss - 1.0) < 2e-3                        # measured 0.09-0.13 %


def test_driver_follows_the_cycle(boomer_dynamic):
    s = boomer_dynamic.series
    err = s["speed_mps"] - s["speed_ref_mps"]
    locked = s["lockup_engaged"] == 1.0
    settled = locked & np.concatenate([np.zeros(20, bool), np.all([locked[i:len(locked) - 20 + i] for i in range(20)], axis=0)])
    assert np.max(np.abs(err[settled])) < 0.03  # m/s, 2 s after the clutch closed
    assert np.max(np.abs(err[locked])) < 0.1  # engagement itself jerks the vehicle (momentum)
    assert np.max(np.abs(err)) < 0.25  # launches lag while the converter's pump spins up
    assert np.sqrt(np.mean(err**2)) < 0.02


def test_dynamic_ledger_closes(boomer_dynamic):
    led = ledger(boomer_dynamic)
    assert abs(led["residual_relative"]) < 1e-3
    # not trivially: dropping a real loss breaks it
    assert led["losses"]["gearbox"] > 1e-3 * led["battery_energy_kWh"]


def test_grade_work_is_mgh(boomer, ramp, boomer_dynamic):
    # distance actually driven times sin(atan(0.14)) on a constant-grade cycle
    s = boomer_dynamic.series
    h = np.sum(s["speed_mps"] * boomer_dynamic.dt_s) * 0.14 / np.sqrt(1 + 0.14**2)
    e_grade = boomer.mass_kg * boomer.gravity_mps2 * h / 3.6e6
    assert summarise(boomer_dynamic)["energy_terms_kWh"]["grade"] == pytest.approx(e_grade, rel=1e-3)


def test_lockup_opens_for_launch_and_closes_at_speed(boomer, boomer_dynamic):
    s = boomer_dynamic.series
    v_eng = boomer.driveline.torque_converter.engage_speed_kmh / 3.6
    cruising = s["speed_mps"] > v_eng + 0.15
    launching = (s["speed_mps"] > 0.05) & (s["speed_mps"] < v_eng - 0.3) & (s["accel_mps2"] > 0)
    assert np.all(s["lockup_engaged"][cruising] == 1.0)
    assert launching.any() and np.all(s["lockup_engaged"][launching] < 1.0)
    assert summarise(boomer_dynamic)["losses_kWh"]["torque_converter"] > 0


def test_batch_matches_single_runs(boomer):
    c = load_cycle(ROOT / "config/cycles/slope_route.yaml")
    masses = np.array([11000.0, 12600.0, 14500.0])
    vb, n = batched(boomer, {"mass_kg": masses})
    batch = summarise(simulate_dynamic(vb, c, batch=n))
    for i, m in enumerate(masses):
        single = summarise(simulate_dynamic(with_values(boomer, {"mass_kg": m}), c))
        assert batch["battery_energy_kWh"][i] == pytest.approx(single["battery_energy_kWh"], rel=1e-12)
    assert batch["battery_energy_kWh"][0] < batch["battery_energy_kWh"][1] < batch["battery_energy_kWh"][2]


def test_regeneration_downhill(boomer):
    c = load_cycle(ROOT / "config/cycles/slope_route.yaml")
    s = summarise(simulate_dynamic(boomer, c))
    assert s["regenerated_kWh"] > 0.1
    assert s["mean_generating_efficiency"] < 1.0


def _downhill(speed_mps=1.39, grade=-0.14, duration_s=300.0):
    t = np.arange(0.0, duration_s + 0.05, 0.1)
    v = np.minimum(speed_mps, 0.25 * t)
    v = np.minimum(v, 0.25 * (duration_s - t))
    return Cycle("downhill", t, np.maximum(v, 0.0), np.full(t.shape, grade))


def test_no_regen_above_soc_limit(boomer):
    c = _downhill()
    assert summarise(simulate_dynamic(boomer, c))["regenerated_kWh"] > 0.1
    full = with_values(boomer, {"battery.initial_soc_pct": 99.5, "controller.regen_soc_max_pct": 95.0})
    s = summarise(simulate_dynamic(full, c))
    assert s["regenerated_kWh"] == pytest.approx(0.0, abs=1e-9)
    assert s["losses_kWh"]["brakes"] > 0.1


def test_deterministic(boomer):
    c = load_cycle(ROOT / "config/cycles/track_shuttle.csv")
    a = simulate_dynamic(boomer, c).series
    b = simulate_dynamic(boomer, c).series
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_uneven_torque_split_refused(boomer):
    import dataclasses

    from rigenergy.components.driveline import for_configuration

    axle = for_configuration(boomer, "axle")
    axle = dataclasses.replace(axle, driveline=dataclasses.replace(axle.driveline, torque_split=(0.7, 0.3)))
    c = Cycle("flat", np.array([0.0, 10.0, 20.0]), np.array([0.0, 1.0, 1.0]), np.zeros(3))
    with pytest.raises(SimulationError, match="equally"):
        simulate_dynamic(axle, c)


def test_batch_rows_equal_single_runs_bit_for_bit(boomer):
    # the kernel runs the rows of a batch in parallel, each with its own buffer of interval sums; an
    # odd batch (the threads get unequal shares) must give every series of every row exactly as a
    # run of that row alone: a shared or unreset buffer, or a row run twice, would not
    c = load_cycle(ROOT / "config/cycles/track_shuttle.csv")
    masses = np.array([11000.0, 12600.0, 14500.0])
    batch = simulate_dynamic(batched(boomer, {"mass_kg": masses})[0], c, batch=3).series
    for i, m in enumerate(masses):
        single = simulate_dynamic(with_values(boomer, {"mass_kg": m}), c).series
        for k, a in single.items():
            assert np.array_equal(batch[k][i], a), (i, k)


def test_compiled_scalar_interp_is_numpys_interp_bit_for_bit():
    # the kernel's table lookups (numerics.interp.interp on a float inside compiled code) must give
    # numpy's np.interp bits: on knots, between them, beyond both ends, at NaN, on a non-uniform grid
    import numba

    from rigenergy.numerics import jit
    from rigenergy.numerics.interp import interp

    jit.register()
    lookup = numba.njit(lambda x, xp, fp: interp(x, xp, fp))
    xp = np.array([0.0, 0.1, 0.25, 0.3, 0.7, 0.85, 1.0])
    fp = np.array([2.1, 1.9, 1.45, 1.3, 1.02, 1.0, 1.0]) * np.pi
    rng = np.random.default_rng(7)
    xs = np.concatenate([xp, rng.uniform(-0.2, 1.2, 500), [np.nextafter(0.3, 1.0), np.nextafter(0.3, 0.0), np.nan]])
    got = np.array([lookup(float(x), xp, fp) for x in xs])
    assert np.array_equal(got, np.interp(xs, xp, fp), equal_nan=True)
