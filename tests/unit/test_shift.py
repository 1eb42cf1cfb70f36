"""The shift stage: hand-checked ledger, limits named, DP against brute force, stochastic DP with
one wind state against the deterministic DP, and the component physics (thermal, charger, ageing)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from rigenergy.components import ageing, charger, thermal
from rigenergy.components import battery as bat
from rigenergy.errors import ConfigError, ShiftInfeasibleError
from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.simulation.cycle import cycle_from_segments
from rigenergy.simulation.cycle import route_from_sections
from rigenergy.study.ddp.options import DDPOptions
from rigenergy.study.ddp.solver import Problem
from rigenergy.study.shift import charging, wind
from rigenergy.study.shift.description import Period, Shift, load_shift
from rigenergy.study.shift.machine import machine
from rigenergy.study.shift.settings import ShiftSettings
from rigenergy.study.shift.simulate import simulate_shift

G = 9.80665
KMH = 1.0 / 3.6


@pytest.fixture(scope="module")
def boomer(repo_root):
    return load_vehicle(repo_root / "config/vehicles/boomer.yaml")


def _flat_leg(v_kmh=5.0, duration_s=300.0):
    return cycle_from_segments({"name": "flat", "sample_rate_Hz": 10, "segments": [
        {"speed_kmh": v_kmh, "duration_s": duration_s, "grade_pct": 0.0, "accel_mps2": 0.25},
        {"speed_kmh": 0.0, "duration_s": 20.0, "grade_pct": 0.0, "accel_mps2": 0.25}]})


def _small_shift(drill_W=60e3, grid_W=150e3, charger_W=20e3, eff=0.9, soc0=60.0, cycle=None):
    """One tram leg, one drilling period, one charge."""
    cycle = cycle or _flat_leg()
    return Shift("hand", ambient_C=25.0, air_speed_mps=1.0, initial_soc_pct=soc0, initial_battery_C=27.0,
                 initial_motor_C=30.0, end_soc_min_pct=0.0, periods=(
                     Period("tram", "leg", cycle=cycle, duration_s=cycle.duration_s),
                     Period("drill", "drill", duration_s=600.0, grid_power_W=grid_W, charger_limit_W=charger_W,
                            charger_efficiency=eff, profile_s=(600.0,), profile_W=(drill_W,)),
                     Period("charge", "charge", duration_s=600.0, grid_power_W=grid_W, charger_limit_W=charger_W,
                            charger_efficiency=eff)))


# ============================================================================ ledger

def test_ledger_of_one_leg_one_drill_one_charge_closes_and_matches_hand_values(boomer):
    st = ShiftSettings()
    sh = _small_shift()
    m = machine(boomer, sh, st)
    r = simulate_shift(m, sh)
    led = r.ledger
    assert abs(led["residual_kWh"]) < 1e-9 * (abs(led["terms_kWh"]["grid"]) + abs(led["terms_kWh"]["battery"]))
    leg, drill, charge = r.periods
    # drilling: the grid carries the 60 kW load plus the charger running at its 20 kW rating (the pack at 60 % SOC
    # accepts 1C = 100 A x ~660 V, more than 20 kW), at 90 % efficiency: (60 + 20 / 0.9) kW x 600 s
    assert drill["energy"]["grid_kWh"] == pytest.approx((60.0 + 20.0 / 0.9) * 600.0 / 3600.0, rel=1e-12)
    assert drill["energy"]["drilling_kWh"] == pytest.approx(60.0 * 600.0 / 3600.0, rel=1e-12)
    assert charge["energy"]["grid_kWh"] == pytest.approx(20.0 / 0.9 * 600.0 / 3600.0, rel=1e-12)
    # auxiliaries: the vehicle's 6 kW over the whole shift
    total_s = sh.duration_s
    assert led["terms_kWh"]["auxiliary"] == pytest.approx(6.0 * total_s / 3600.0, rel=1e-9)
    # wheels of the flat leg: rolling c_r m g over the distance plus drag 1/2 rho A c_d v^2 over it (the inertia
    # term telescopes to 1/2 m (v_end^2 - v_start^2) = 0); the ramps change the drag and the motor-side inertia
    # (the torque converter slips at the launch) a little
    c = sh.periods[0].cycle
    d = c.distance_m
    v = 5.0 * KMH
    rolling = 0.03 * 12600 * G * d
    drag = 0.5 * 1.2 * 6.0 * 0.9 * v * v * d
    assert leg["energy"]["wheels_kWh"] * 3.6e6 == pytest.approx(rolling + drag, rel=2e-3)
    # the pack's charge: coulomb counting of the current, against the SOC change
    f = r.frame
    q_Ah = float(np.sum(f["battery_current_A"] * f["dt_s"])) / 3600.0
    assert r.summary["soc_end_pct"] == pytest.approx(60.0 - 100.0 * q_Ah / 100.0, abs=1e-6)


def test_drilling_comes_from_the_grid_first_and_the_rest_charges(boomer):
    st = ShiftSettings()
    sh = _small_shift(drill_W=140e3, grid_W=150e3, charger_W=50e3, eff=1.0)
    r = simulate_shift(machine(boomer, sh, st), sh)
    drill = r.frame[r.frame["period"] == 1]
    # only 10 kW of grid is left for the charger: DC bus loads first, the remainder into the pack
    assert np.allclose(drill["grid_W"], 150e3)
    bus = drill["auxiliary_W"] + drill["cooling_W"]
    assert np.all(drill["charge_W"] < 10e3 - bus * 0.9)


# ============================================================================ limits

def test_a_shift_the_pack_cannot_carry_names_the_leg_the_time_and_the_soc_window(boomer):
    ramp = cycle_from_segments({"name": "ramp", "sample_rate_Hz": 2, "segments": [
        {"speed_kmh": 5.0, "duration_s": 3600.0, "grade_pct": 14.0}]})
    sh = _small_shift(cycle=ramp, soc0=60.0)
    with pytest.raises(ShiftInfeasibleError) as e:
        simulate_shift(machine(boomer, sh, ShiftSettings()), sh)
    assert e.value.limit == "SOC window" and e.value.period == "leg"
    assert 0 < e.value.time_s < 3600.0
    assert "leg" in str(e.value) and "SOC window" in str(e.value)


def test_drilling_above_the_grid_supply_is_a_charger_limit(boomer):
    sh = _small_shift(drill_W=160e3, grid_W=150e3)
    with pytest.raises(ShiftInfeasibleError) as e:
        simulate_shift(machine(boomer, sh, ShiftSettings()), sh)
    assert e.value.limit == "charger" and e.value.period == "drill"
    assert e.value.time_s == pytest.approx(sh.periods[0].duration_s)


def test_a_pack_temperature_limit_is_named(boomer):
    st = ShiftSettings.from_mapping({"thermal": {"battery": {"max_temperature_C": 27.05}}})
    climb = cycle_from_segments({"name": "climb", "sample_rate_Hz": 2, "segments": [
        {"speed_kmh": 5.0, "duration_s": 480.0, "grade_pct": 14.0}]})
    sh = _small_shift(cycle=climb, soc0=90.0)
    with pytest.raises(ShiftInfeasibleError) as e:
        simulate_shift(machine(boomer, sh, st), sh)
    assert e.value.limit == "temperature" and e.value.period == "leg" and "27.05" in str(e.value)


def test_settings_reject_unknown_keys():
    with pytest.raises(ConfigError, match="colour"):
        ShiftSettings.from_mapping({"thermal": {"battery": {"colour": 1}}})
    with pytest.raises(ConfigError, match="wind"):
        ShiftSettings.from_mapping({"wind": {"initial": [0.5, 0.2, 0.2]}})


def test_shipped_shift_loads_and_lasts_eight_hours(repo_root):
    sh = load_shift(repo_root / "config/shifts/boomer_8h.yaml")
    assert sh.duration_s == pytest.approx(8 * 3600.0, abs=1.0)
    assert [p.kind for p in sh.periods].count("tram") == 4


# ============================================================================ charging DP

def test_charging_dp_equals_brute_force_and_beats_full_power(boomer):
    st = ShiftSettings.from_mapping({"charging_dp": {"levels": [0.0, 0.5, 1.0], "soc_step_pct": 2.0,
                                                     "soc_margin_pct": 2.0}})
    base = _small_shift(soc0=70.0)
    sh = dataclasses.replace(base, periods=base.periods + (
        Period("tram", "leg_2", cycle=base.periods[0].cycle, duration_s=base.periods[0].duration_s),
        Period("charge", "charge_2", duration_s=600.0, grid_power_W=150e3, charger_limit_W=20e3,
               charger_efficiency=0.9)))
    m = machine(boomer, sh, st)
    full = simulate_shift(m, sh)
    t = charging.build_tables(m, sh, full)
    dp, bf = charging.solve(t), charging.brute_force(t)
    assert bf["sequences"] == 3 ** 3
    assert dp["cost_EUR"] == bf["cost_EUR"]
    assert dp["level_index"] == bf["level_index"]
    # exhaustively: no sequence is cheaper than the DP's
    assert all(charging.sequence_cost(t, s) >= dp["cost_EUR"] for s in itertools.product(range(3), repeat=3))
    assert dp["cost_EUR"] <= charging.sequence_cost(t, [2, 2, 2])


# ============================================================================ stochastic DP

@pytest.fixture(scope="module")
def small_problem(boomer):
    route = route_from_sections([{"length_m": 100, "grade_pct": 10, "max_speed_kmh": 8},
                                 {"length_m": 60, "grade_pct": -8, "max_speed_kmh": 8}], "tiny")
    p = Problem(boomer, route, DDPOptions(ds_m=5.0, n_speeds=40, max_trip_time_s=150.0, soc_passes=1, backend="numpy"))
    p.build(np.full(p.stages.n, 90.0))
    return p


def test_stochastic_dp_with_one_wind_state_equals_the_deterministic_dp(small_problem):
    p = small_problem
    det, _ = p.solve_time_limited(150.0)
    tables = wind.wind_tables(p, (0.0,))
    assert np.array_equal(tables[0].base, p.tables.base) and np.array_equal(tables[0].time, p.tables.time)
    j0, policy = wind.sdp_sweep(tables, det.lam, p, np.array([[1.0]]), wind.segment_starts(p, 20.0))
    assert j0[p.i_start, 0] == det.cost
    idx = [p.i_start]
    for k in range(p.stages.n):
        idx.append(int(policy[k, idx[-1], 0]))
    assert np.array_equal(idx, det.idx)


def test_identical_wind_states_give_the_deterministic_value_whatever_the_chain(small_problem):
    p = small_problem
    det, _ = p.solve_time_limited(150.0)
    tables = wind.wind_tables(p, (0.0, 0.0, 0.0))
    trans = np.array([[0.2, 0.5, 0.3], [0.1, 0.1, 0.8], [0.6, 0.2, 0.2]])
    j0, _ = wind.sdp_sweep(tables, det.lam, p, trans, wind.segment_starts(p, 20.0))
    assert np.allclose(j0[p.i_start], det.cost, rtol=1e-12)


def test_stochastic_policy_is_no_worse_than_the_deterministic_plan_in_wind(small_problem):
    p = small_problem
    det, _ = p.solve_time_limited(150.0)
    states, trans, init = (-3.0, 0.0, 3.0), np.array([[0.8, 0.2, 0.0], [0.1, 0.8, 0.1], [0.0, 0.2, 0.8]]), \
        np.array([0.3, 0.4, 0.3])
    tables = wind.wind_tables(p, states)
    starts = wind.segment_starts(p, 20.0)
    j0, policy = wind.sdp_sweep(tables, det.lam, p, trans, starts)
    e = wind.open_loop_expectation(tables, p, det.idx, trans, init, starts)["energy_J"]
    assert float(j0[p.i_start] @ init) <= e + det.lam * det.trip_time_s + 1e-6
    # headwind costs more drag work than calm air on every moving transition (hand: (v+w)|v+w| > v^2 for w > 0)
    f = wind.wind_density_factor(p.v, p.v, 3.0)
    assert np.all(f[1:, 1:] > 1.0) and np.all(wind.wind_density_factor(p.v, p.v, 0.0) == 1.0)


# ============================================================================ components

def test_lumped_thermal_step_is_the_exact_solution_and_the_filter_repeats_it():
    c, ua_c, ua_a, q, tc, ta, t0, dt = 4e5, 200.0, 20.0, 1500.0, 25.0, 30.0, 27.0, 10.0
    t_eq = (q + ua_c * tc + ua_a * ta) / (ua_c + ua_a)
    t_hand = t_eq + (t0 - t_eq) * math.exp(-(ua_c + ua_a) * 3 * dt / c)
    heat = np.full(3, q)
    series = thermal.temperature_series_C(t0, heat, dt, c, ua_c, tc, ua_a, ta)
    assert series[-1] == pytest.approx(t_hand, rel=1e-12)
    stepped = t0
    for h in (900.0, 1500.0, 2500.0):
        stepped = thermal.step_temperature_C(stepped, h, dt, c, ua_c, tc, ua_a, ta)
    assert thermal.temperature_series_C(t0, [900.0, 1500.0, 2500.0], dt, c, ua_c, tc, ua_a, ta)[-1] == \
        pytest.approx(stepped, rel=1e-12)


def test_battery_heat_entropic_term_and_chiller_cop():
    assert thermal.battery_heat_W(100.0, 0.1, 25.0, 0.0) == pytest.approx(1000.0)
    # I T dU/dT: 100 A x 298.15 K x 1e-4 V/K = 2.98 W less heat on discharge
    assert thermal.battery_heat_W(100.0, 0.1, 25.0, 1e-4) == pytest.approx(1000.0 - 100.0 * 298.15 * 1e-4)
    cop = thermal.chiller_cop(35.0, 25.0, 0.4, 5.0, 100.0)
    assert cop == pytest.approx(0.4 * (20.0 + 273.15) / 20.0)
    assert thermal.chiller_cop(45.0, 25.0, 0.4, 5.0, 100.0) < cop
    assert thermal.cooling_power_W(600.0, 3.0, 100.0, 1.0) == pytest.approx(300.0)
    assert thermal.derating_factor([100.0, 130.0, 160.0], 110.0, 150.0).tolist() == [1.0, 0.5, 0.0]


def test_cccv_is_cc_below_and_cv_at_the_top(boomer):
    # a 3C charge limit, so that the cell voltage limit (3.65 V) binds near the top of the OCV curve
    b = dataclasses.replace(boomer.battery, cell=dataclasses.replace(boomer.battery.cell, max_charge_current_A=300.0))
    n_s = b.cells_in_series
    ocv, r = bat.ocv_V(b, 50.0), bat.resistance_ohm(b, 50.0, 25.0)
    # CC: 300 A at the terminal voltage OCV + R I (3.29 V + 0.8 mOhm x 300 A per cell, below 3.65 V)
    assert charger.cccv_power_W(b, ocv, r) == pytest.approx(300.0 * (ocv + r * 300.0), rel=1e-12)
    ocv, r = bat.ocv_V(b, 100.0), bat.resistance_ohm(b, 100.0, 25.0)
    # CV: the terminal voltage held at n_s x 3.65 V, the current (U_max - OCV) / R (hand: (3.65 - 3.55) / 0.8 mOhm)
    i_cv = (n_s * 3.65 - ocv) / r
    assert i_cv == pytest.approx((3.65 - 3.55) / 0.8e-3, rel=1e-9) and i_cv < 300.0
    assert charger.cccv_power_W(b, ocv, r) == pytest.approx(i_cv * n_s * 3.65, rel=1e-12)
    assert charger.cccv_power_W(b, ocv, r, derating=0.5) == pytest.approx(0.5 * i_cv * (ocv + r * 0.5 * i_cv))
    assert charger.charger_output_W(150e3, 140e3, 50e3, 0.9) == pytest.approx(9e3)
    assert charger.charger_output_W(150e3, 10e3, 50e3, 0.9) == pytest.approx(50e3)


def test_wang_cycle_term_and_life_by_hand():
    k = ageing.cycle_rate(0.5, 25.0, (0.5, 2.0), (31630.0, 21681.0), 31700.0, 370.3)
    assert k == pytest.approx(31630.0 * math.exp(-(31700.0 - 370.3 * 0.5) / (8.314462618 * 298.15)))
    # a constant rate: Q = k A^z, so 20 % after A = (20 / k)^(1 / 0.55) Ah
    a_eol = (20.0 / k) ** (1 / 0.55)
    v_per_rep = ageing.virtual_increment(k, 1.0, 0.55)         # 1 Ah per repetition
    n = ageing.repetitions_to_fade(v_per_rep, 0.55, 0.0, 0.5, 20.0)
    assert n == pytest.approx(a_eol, rel=1e-9)
    # two terms: each alone would last longer than both together
    n2 = ageing.repetitions_to_fade(v_per_rep, 0.55, 0.01, 0.5, 20.0)
    assert n2 < n and n2 < 20.0 ** 2 / 0.01


# ============================================================================ command line and report

def test_cli_names_the_infeasible_period_and_exits_2(tmp_path, repo_root, capsys):
    from rigenergy.cli import main

    shift = tmp_path / "bad.yaml"
    shift.write_text(f"""name: bad
ambient_temperature_C: 25
ventilation_air_speed_mps: 1
periods:
  - {{kind: tram, name: leg, cycle: {repo_root / 'config/cycles/slope_route.yaml'}}}
  - {{kind: drill, name: too_much, duration_s: 600, grid_power_kW: 50, charger_limit_kW: 20,
      profile: [{{duration_s: 100, hydraulic_power_kW: 90, compressor_power_kW: 8}}]}}
""", encoding="utf-8")
    code = main(["shift", "--vehicle", str(repo_root / "config/vehicles/boomer.yaml"), "--shift", str(shift),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "too_much" in err and "charger limit" in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_shift_section_is_absent_without_results_and_quotes_the_thesis():
    from rigenergy.report.shift_section import THESIS_6_3_1, THESIS_6_3_3, shift_section

    assert shift_section([], []) is None
    assert "cooling system and the drill" in THESIS_6_3_1 and "stochastic dynamic programming" in THESIS_6_3_3


# ============================================================================ batch of charger ratings (sizing)

def _same_result(a, b) -> None:
    """Two ShiftResults (or ShiftInfeasibleErrors) equal to the bit."""
    assert type(a) is type(b)
    if isinstance(a, ShiftInfeasibleError):
        assert (a.limit, a.period, a.time_s, str(a)) == (b.limit, b.period, b.time_s, str(b))
        return
    assert a.summary == b.summary and a.ageing == b.ageing and a.ledger == b.ledger and a.periods == b.periods
    assert list(a.frame.columns) == list(b.frame.columns)
    for col in a.frame.columns:
        assert np.array_equal(a.frame[col].to_numpy(), b.frame[col].to_numpy()), col


@pytest.mark.parametrize("soc0, charger_W, outcomes", [
    (60.0, (20e3, 5e3, 60e3), ["ok", "ok", "ok"]),
    (23.0, (0.0, 20e3, 1e3), ["SOC window", "ok", "SOC window"]),   # two fail in the drilling period
    (21.0, (0.0, 20e3), ["SOC window", "SOC window"]),              # all fail in the tram leg
])
def test_a_batch_of_charger_ratings_gives_every_shift_its_own_numbers_and_errors(boomer, soc0, charger_W, outcomes):
    """simulate_shifts = simulate_shift one by one, to the bit, also where some shifts break a limit
    (SOC window, soc_min_pct 20 %) in a period that the others get through (then the period is redone
    shift by shift) and where all of them do."""
    from rigenergy.study.shift.batch import simulate_shifts

    st = ShiftSettings()
    base = _small_shift(drill_W=60e3, soc0=soc0)
    shifts = [base.with_charger_limit(w) for w in charger_W]
    m = machine(boomer, base, st)
    one = []
    for s in shifts:
        try:
            one.append(simulate_shift(m, s))
        except ShiftInfeasibleError as exc:
            one.append(exc)
    assert [r.limit if isinstance(r, ShiftInfeasibleError) else "ok" for r in one] == outcomes
    batch = simulate_shifts(m, shifts)
    assert len(batch) == len(shifts)
    for a, b in zip(batch, one):
        _same_result(a, b)


def test_per_state_resistance_is_the_resistance_of_each_state_alone(boomer):
    from rigenergy.study.shift.simulate import per_state_resistance_ohm

    b = boomer.battery
    soc, temp = np.array([12.0, 50.0, 97.0]), np.array([-3.0, 24.3, 41.7])
    got = per_state_resistance_ohm(b, soc, temp)
    want = [float(bat.resistance_ohm(b, np.asarray(s), np.asarray(t))) for s, t in zip(soc, temp)]
    assert got.tolist() == want
