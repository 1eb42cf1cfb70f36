"""The two QSS engines (simulate_qss(engine="numpy" | "compiled")) agree.

The numpy engine solves the SOC-current coupling by a fixed point stopped when a pass changes
SOC by less than ``soc_tol_pct``; the compiled engine solves the same equations exactly in one
pass. Run at a tight tolerance (1e-10 %), the numpy engine's iterate is within ~1e-10 % of the
exact SOC, so every series must agree to about that relative size (here 1e-7 of each series'
scale, margin for the sensitivity of currents and losses to SOC) and the 0/1 flags exactly; at
the default tolerance the SOCs differ by less than ``soc_tol_pct`` itself (one pass contracts
the change about 150-fold, so the iterate is within tol/150 of the limit plus the last change).
Cases are the repository's vehicles (test_vehicle carries BMS limits) and duties, the other
driveline configurations, and synthetic edge cases built here.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigenergy.components.driveline import for_configuration
from rigenergy.errors import BatteryLimitError
from rigenergy.parameters.vehicle import LossModel, Motor, Planetary, batched, with_values
from rigenergy.simulation.cycle import Cycle
from rigenergy.simulation.qss import SERIES_NAMES, simulate_qss

TIGHT = dict(soc_tol_pct=1e-10, max_soc_iterations=60)
FLAGS = ("lockup_engaged", "motor_torque_exceeded", "battery_current_exceeded")
PLANETARY = Planetary(ring_teeth=84, sun_teeth=21, efficiency=0.97)
HUB_MOTOR = Motor(max_torque_Nm=8000.0, max_power_W=40000.0, max_speed_rpm=400.0, rotor_inertia_kgm2=0.5,
                  mass_kg=200.0, loss_model=LossModel(1e-4, 2.0, 0.0, 50.0))


def assert_engines_agree(a, b, rel=1e-7):
    assert list(a.series) == list(b.series)
    for k in a.series:
        x, y = np.asarray(a.series[k], dtype=float), np.asarray(b.series[k], dtype=float)
        assert x.shape == y.shape, k
        if k in FLAGS:
            assert np.array_equal(x, y), k
        else:
            scale = max(np.max(np.abs(x)), 1e-300)
            assert np.max(np.abs(x - y)) <= rel * scale, (k, np.max(np.abs(x - y)), scale)


def both(vehicle, cycle, **kw):
    return simulate_qss(vehicle, cycle, **TIGHT, **kw), simulate_qss(vehicle, cycle, engine="compiled", **kw)


@pytest.mark.parametrize("vname", ["boomer", "test_vehicle"])
@pytest.mark.parametrize("cname", ["boomer_ramp.yaml", "slope_route.yaml"])
def test_compiled_agrees_with_numpy_on_the_duties(vehicles, cycles, vname, cname):
    a, b = both(vehicles[vname], cycles[cname])
    assert list(b.series) == list(SERIES_NAMES) and list(a.series) == list(SERIES_NAMES)
    assert_engines_agree(a, b)
    assert b.meta["engine"] == "compiled" and b.meta["soc_iterations"] == 1


def test_default_tolerance_bounds_the_soc_difference(boomer, test_vehicle, boomer_ramp):
    for v in (boomer, test_vehicle):
        tol = 1e-4
        a = simulate_qss(v, boomer_ramp, soc_tol_pct=tol)
        b = simulate_qss(v, boomer_ramp, engine="compiled")
        d = np.max(np.abs(a.series["soc_pct"] - b.series["soc_pct"]))
        assert 0.0 < d < tol  # not identical (a fixed point is not the exact solution), within its tolerance


@pytest.mark.parametrize("conf", ["axle", "hub", "hub_planetary"])
def test_compiled_agrees_on_the_other_configurations(boomer, slope_route, conf):
    v = (for_configuration(boomer, "hub", motor=HUB_MOTOR) if conf == "hub"
         else for_configuration(boomer, conf, planetary=PLANETARY))
    a, b = both(v, slope_route)
    assert b.meta["configuration"] == conf and b.meta["n_motors"] == a.meta["n_motors"] > 1
    assert_engines_agree(a, b)


def test_compiled_agrees_with_a_tabulated_motor_map(boomer, slope_route, tmp_path):
    """A motor from a CSV efficiency table (written here from the boomer's loss model): the
    kernel's bilinear lookup against the numpy engine's."""
    from rigenergy.components.motor import EfficiencyMap

    path = tmp_path / "map.csv"
    EfficiencyMap.from_motor(boomer.motor).to_frame(n_speed=13, n_torque=17).to_csv(path, index=False)
    mapped = with_values(boomer, {"motor.efficiency_map_file": path, "motor.loss_model": None})
    a, b = both(mapped, slope_route)
    assert b.meta["motor_map"].table_loss_W is not None
    assert_engines_agree(a, b)


def test_compiled_batch_equals_its_single_runs_and_the_numpy_batch(boomer, boomer_ramp):
    c1 = boomer_ramp.resampled(1.0)
    vals = {"mass_kg": np.array([11000.0, 12500.0, 14000.0]), "aux_power_W": np.array([3000.0, 6000.0, 9000.0]),
            "driveline.gearbox.ratio": np.array([4.0, 5.0, 6.0])}
    vb, n = batched(boomer, vals)
    b = simulate_qss(vb, c1, engine="compiled")
    for i in range(n):
        single = simulate_qss(with_values(boomer, {k: float(x[i]) for k, x in vals.items()}), c1, engine="compiled")
        for k in ("battery_internal_power_W", "soc_pct", "loss_gearbox_W", "brake_power_W"):
            assert np.array_equal(b.series[k][i], single.series[k]), k
    a = simulate_qss(vb, c1, **TIGHT)
    assert_engines_agree(a, b)
    assert b.series["soc_pct"].shape == (n, len(c1.dt_s))


def test_keep_returns_only_the_named_series_with_the_same_values(boomer, slope_route):
    full = simulate_qss(boomer, slope_route, engine="compiled")
    keep = ("battery_internal_power_W", "loss_gearbox_W", "speed_mps")
    part = simulate_qss(boomer, slope_route, engine="compiled", keep=keep)
    assert tuple(part.series) == keep
    for k in keep:
        assert np.array_equal(part.series[k], full.series[k])
    with pytest.raises(KeyError, match="no_such_series"):
        simulate_qss(boomer, slope_route, engine="compiled", keep=("no_such_series",))


# ------------------------------------------------------------------------------------- edge cases
def _descent(rate_Hz=10.0, seconds=150.0, grade=-0.14, speed=10.0 / 3.6):
    t = np.arange(int(seconds * rate_Hz) + 1) / rate_Hz
    v = np.minimum(speed, 0.4 * t)
    v = np.minimum(v, 0.4 * (t[-1] - t))
    return Cycle("descent", t, v, np.full_like(t, grade))


def test_regen_limit_binding(boomer):
    """A 5 A cell charge limit: the regen torque is raised (bisection) to what the pack takes."""
    limited = with_values(boomer, {"battery.cell.max_charge_current_A": 5.0})
    a, b = both(limited, _descent())
    n_p = limited.battery.cells_in_parallel
    assert np.min(b.series["battery_current_A"]) == pytest.approx(-5.0 * n_p, rel=1e-6)  # the limit binds
    assert np.sum(b.series["brake_power_W"] < -1.0) > 100
    assert_engines_agree(a, b)


def test_bms_derating_in_the_cold(test_vehicle):
    """test_vehicle's BMS tables: at -2 degC the charge current is derated to 0.12 C."""
    a, b = both(test_vehicle, _descent(), battery_temperature_C=-2.0, soc0_pct=50.0)
    assert np.min(b.series["battery_current_A"]) == pytest.approx(-0.12 * 200.0, rel=1e-6)
    assert_engines_agree(a, b)


def test_soc_at_the_regen_maximum(boomer):
    """Starting above regen_soc_max_pct: no regeneration while moving (the motor only coasts; what its
    rotor gives back while decelerating is all that reaches the pack), the brakes take the rest."""
    soc_max = boomer.controller.regen_soc_max_pct
    no_aux = with_values(boomer, {"aux_power_W": 0.0})
    a, b = both(no_aux, _descent(seconds=60.0), soc0_pct=soc_max + 0.5)
    free = simulate_qss(no_aux, _descent(seconds=60.0), engine="compiled", soc0_pct=50.0)
    assert np.min(b.series["battery_current_A"]) > 0.1 * np.min(free.series["battery_current_A"])
    assert np.sum(b.series["brake_power_W"]) < np.sum(free.series["brake_power_W"]) - 1e5  # (negative: absorbed)
    assert np.all(b.series["soc_pct"] >= soc_max)
    assert_engines_agree(a, b)


def test_standstill_draws_only_the_auxiliaries(boomer):
    t = np.arange(101) * 0.1
    still = Cycle("still", t, np.zeros_like(t), np.full_like(t, 0.05))
    a, b = both(boomer, still)
    p_aux = boomer.aux_power_W / boomer.dcdc_efficiency
    assert np.array_equal(b.series["battery_power_W"], np.full(100, p_aux))
    assert np.all(b.series["motor_electrical_power_W"] == 0.0) and np.all(b.series["brake_power_W"] == 0.0)
    assert_engines_agree(a, b)


def test_converter_open_at_low_speed(boomer, boomer_ramp):
    """Below the engage speed the converter works: the motor runs faster than the locked kinematics."""
    a, b = both(boomer, boomer_ramp)
    s = b.series
    open_ = (s["lockup_engaged"] == 0.0) & (s["speed_mps"] > 0) & (s["wheel_power_W"] > 0)
    assert np.count_nonzero(open_) > 100
    ratio = boomer.driveline.gearbox.ratio * boomer.driveline.differential.ratio
    locked_speed = ratio * s["speed_mps"] / boomer.wheel_radius_m
    assert np.all(s["motor_speed_radps"][open_] > locked_speed[open_])
    assert_engines_agree(a, b)


def test_pack_too_small_raises(boomer, slope_route):
    tiny = with_values(boomer, {"battery.cells_in_parallel": 1, "battery.cell.capacity_Ah": 1.0,
                                "battery.cell.max_discharge_current_A": 1e6})
    tiny = with_values(tiny, {"battery.cells_in_series": 20})
    with pytest.raises(BatteryLimitError, match="cannot deliver"):
        simulate_qss(tiny, slope_route, engine="compiled")


def test_engine_is_chosen_by_argument_only(boomer, slope_route):
    with pytest.raises(ValueError, match="engine"):
        simulate_qss(boomer, slope_route, engine="fast")
    with pytest.raises(ValueError, match="one battery temperature"):
        simulate_qss(boomer, slope_route, engine="compiled",
                     battery_temperature_C=np.full(len(slope_route.dt_s), 20.0))
    # the default stays the numpy engine even with the kernel module loaded
    import rigenergy.simulation.qss_kernel  # noqa: F401
    assert "engine" not in simulate_qss(boomer, slope_route).meta


def test_simulate_files_passes_the_engine(vehicles_dir, cycles_dir):
    """The command line's path (`rigenergy simulate --engine compiled`): the same summary to within
    the numpy engine's SOC tolerance."""
    from rigenergy.simulation.run import simulate_files

    a, _ = simulate_files(vehicles_dir / "boomer.yaml", cycles_dir / "slope_route.yaml", series=False)
    b, _ = simulate_files(vehicles_dir / "boomer.yaml", cycles_dir / "slope_route.yaml", series=False,
                          engine="compiled")
    assert a.keys() == b.keys()
    assert b["battery_energy_kWh"] == pytest.approx(a["battery_energy_kWh"], rel=1e-6)
    assert b["battery_energy_kWh"] != a["battery_energy_kWh"]  # the engine was switched
    assert b["soc_end_pct"] == pytest.approx(a["soc_end_pct"], abs=1e-4)


def test_compiled_batch_with_an_initial_soc_per_row(boomer, slope_route):
    vb, n = batched(boomer, {"mass_kg": np.array([11000.0, 12000.0, 13000.0])})
    soc0 = np.array([[40.0], [70.0], [96.0]])
    a = simulate_qss(vb, slope_route, soc0_pct=soc0, **TIGHT)
    b = simulate_qss(vb, slope_route, soc0_pct=soc0, engine="compiled")
    np.testing.assert_allclose(b.series["soc_pct"][:, 0], soc0[:, 0])
    assert_engines_agree(a, b)


def test_memoised_inputs_follow_the_vehicle_and_the_arguments(boomer, slope_route):
    """The compiled engine keeps a vehicle's packed parameters and a cycle's interval arrays per
    object (qss_kernel.memo): a changed copy of the vehicle, another initial SOC or temperature
    must give that case's numbers, not the cached ones (references: the numpy engine)."""
    first = simulate_qss(boomer, slope_route, engine="compiled")
    heavier = with_values(boomer, {"mass_kg": boomer.mass_kg * 1.2})
    for kw, v in ((dict(), heavier), (dict(soc0_pct=70.0), boomer), (dict(battery_temperature_C=-2.0), boomer)):
        a, b = both(v, slope_route, **kw)
        assert_engines_agree(a, b)
        assert not np.array_equal(b.series["battery_current_A"], first.series["battery_current_A"]), kw
    again = simulate_qss(boomer, slope_route, engine="compiled")
    assert all(np.array_equal(again.series[k], first.series[k]) for k in first.series)
    with pytest.raises(ValueError):
        again.dt_s[0] = 1.0  # the memoised cycle arrays are read-only
