"""A second virtual test rig whose physics this project's model does not share (docs/rig.md, "The variant rig").

The project's own rig (:mod:`rigenergy.synthetic.rig`) drives the study model's dynamic kernel, so
logs it writes show self-consistency only. This rig is written separately, with its own equations
and integration, and makes structurally different choices wherever a real machine may:

- **lockup by turbine speed with a debounce**: the clutch engages once the turbine (gearbox input)
  has turned faster than the equivalent of 4.5 km/h for 0.4 s and opens below 2 km/h (the model:
  vehicle-speed thresholds, kick-down);
- **a BMS that only counts coulombs** (its own current measurement, nominal capacity) and starts
  with an offset drawn per log (uniform +-2 %-points: an OCV lookup error at power-up); it never
  re-anchors;
- **no driver kick-down**, a PI driver with a road-load feed-forward, friction brakes for what the
  motor may not regenerate (open clutch, low speed);
- **a battery of its own**: OCV and R(SOC, T) from the vehicle file's tables (the data sheet), one or
  two RC pairs with their own time constants, a lumped thermal model, the current solved from the
  power each step;
- **optional truths beyond the model's vocabulary**: friction on the turbine (gearbox input)
  shaft, an additive grade-sensor bias, a Butler-Volmer (asinh) charge-transfer overpotential of
  the cells; a voltage-sensor gain (in the vocabulary since issue 13, logged = true (1 + gain));
- **bench logs from a cycler**: current pulses of 200-420 A with rests and charge pulses while
  the machine stands still.

Only the vehicle file's data (masses, ratios, converter curves, cell tables, motor loss map) and
the raw-log format are shared. :func:`make_variant_logs` writes ``manifest.yaml`` (without the
``source`` key, so that the pipeline has to detect the bench logs) and one CSV per log.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np
import yaml

from rigenergy.components.ageing import R_GAS_J_PER_MOL_K, ZERO_C_IN_K
from rigenergy.components import battery as bat
from rigenergy.components.driveline import topology, wheel_equivalent_mass_kg
from rigenergy.components.motor import EfficiencyMap
from rigenergy.io.files import write_text
from rigenergy.io.logformat import COLUMNS, FORMAT_VERSION, MANIFEST_NAME
from rigenergy.parameters.effects import IDLE_LOSS_REFERENCE_RADPS
from rigenergy.parameters.vehicle import Vehicle, load_vehicle
from rigenergy.synthetic.rig import csv_text
from rigenergy.units import KMH, KMH_PER_MPS, RADPS_TO_RPM, S_PER_H

DT_S = 0.002            # integration step
SAMPLE_S = 0.1          # logger sample (means over it)
LOCK_ON_KMH = 4.5       # turbine speed (as vehicle speed) above which the clutch engages ...
LOCK_DEBOUNCE_S = 0.4   # ... after this long
LOCK_OFF_KMH = 2.0      # and below which it opens
THERMAL_J_PER_K = 384 * 2.0 * 1100.0  # the variant pack's heat capacity (384 cells of 2 kg)
THERMAL_K_PER_W = 0.015               # and its thermal resistance to the ambient
NOISE = {"vehicle_speed_kmh": 0.05, "wheel_speed_rpm": 0.15, "motor_speed_rpm": 2.0, "motor_torque_Nm": 2.5,
         "battery_voltage_V": 0.3, "battery_current_A": 0.4, "battery_temp_C": 0.1, "grade_pct": 0.05}
RESOLUTION = {"vehicle_speed_kmh": 0.01, "wheel_speed_rpm": 0.01, "motor_speed_rpm": 0.5, "motor_torque_Nm": 0.1,
              "battery_voltage_V": 0.1, "battery_current_A": 0.1, "battery_soc_pct": 0.1, "battery_temp_C": 0.1,
              "grade_pct": 0.1}


@dataclass(frozen=True)
class VariantTruth:
    """What the variant machine really is (magnitudes in the units of docs/rig.md where the effect
    is in the vocabulary; the others are documented here)."""

    inertia_kgm2: float | None = None        # transmission inertia (None: the vehicle file's)
    coulomb_friction_Nm: float | None = None  # pump-shaft friction (None: the vehicle file's)
    viscous_friction_Nms: float | None = None
    effects: dict = field(default_factory=dict)  # vocabulary ids -> magnitude
    turbine_friction_Nm: float = 0.0          # constant drag on the turbine (gearbox input) shaft
    voltage_gain: float = 0.0                 # logged voltage = true (1 + gain)
    grade_bias_pct: float = 0.0               # logged grade = true + bias (%-points)
    rc_pairs: tuple = ((35.0,),)              # time constants (s) of the RC pairs of rc_polarisation
    # a charge-transfer overpotential outside the vocabulary (Butler-Volmer, symmetric, alpha = 0.5):
    # eta = (2 R T / F) asinh(i_cell / (2 i0)) per cell; i0 the exchange current per cell (A; 0: none)
    bv_exchange_A: float = 0.0
    bms_offset_max_pct: float = 2.0           # the BMS starts off by U(-max, max) %-points
    # --- drive side (issue 13 cause 6) ---
    idle_loss_power: tuple = (0.0, 2.0)       # (m N m at 200 rad/s, k): gearbox_idle_loss_power's P0 = m w_ref (w/w_ref)^k
    brake_drag_N: float = 0.0                 # a dragging brake (force at the wheels) ...
    brake_drag_above_kmh: float = 9.0         # ... acting only above this speed (outside the vocabulary)
    bms_derating: bool = True                 # the BMS limits the charge current by the vehicle file's
    #                                           battery.bms_limits (cold derating; the pack's own limit)


# ----------------------------------------------------------------------------- drive profiles

def profile(segments: list[dict], repeat: int, dt: float = DT_S) -> tuple[np.ndarray, np.ndarray]:
    """Reference speed (m/s) and true grade (rise/run) every ``dt``: each segment ramps to its speed at
    its acceleration and holds it for its duration, on its grade."""
    v_ref, grade = [], []
    v = 0.0
    for _ in range(repeat):
        for s in segments:
            target = float(s["speed_kmh"]) * KMH
            acc = float(s["accel_mps2"])
            n_ramp = int(abs(target - v) / max(acc, 1e-3) / dt)
            ramp = v + np.sign(target - v) * acc * dt * np.arange(1, n_ramp + 1)
            hold = np.full(int(float(s["duration_s"]) / dt), target)
            seg = np.concatenate([ramp, hold])
            v_ref.append(seg)
            grade.append(np.full(len(seg), float(s["grade_pct"]) / 100.0))
            v = target
    v_ref.append(np.zeros(int(10.0 / dt)))
    grade.append(np.zeros(int(10.0 / dt)))
    return np.concatenate(v_ref), np.concatenate(grade)


# ----------------------------------------------------------------------------- mechanics

@numba.njit(cache=True)
def _converter(w_p, w_t, phi_tab, psi_tab, xi_tab, rho_d5):
    """(pump torque, turbine torque): data-sheet curves; overrun as a coupling driven by the turbine."""
    wp = max(w_p, 0.0)
    wt = max(w_t, 0.0)
    if wt <= wp:
        phi = wt / wp if wp > 1e-9 else 0.0
        tp = np.interp(phi, phi_tab, xi_tab) * rho_d5 * wp * wp
        return tp, np.interp(phi, phi_tab, psi_tab) * tp
    phi = wp / wt
    tp = -np.interp(phi, phi_tab, xi_tab) * rho_d5 * wt * wt
    return tp, tp


@numba.njit(cache=True)
def _gear_out(p_in, w_in, eta, a, b, c=0.0, k=1.0):
    """Power after a gear stage: the idle loss a w + b w^2 + c |w|^k at its input, then the efficiency."""
    p = p_in - (a * abs(w_in) + b * w_in * w_in + (c * abs(w_in) ** k if c != 0.0 else 0.0))
    return p * eta if p >= 0.0 else p / eta


@numba.njit(cache=True)
def _net_force(t_in, w_t, v, f_road, f_brake, i_tot, r, i1, eta1, a1, b1, c_pow, k_pow, eta2, a2, b2):
    """Net force on the vehicle (N) from the torque ``t_in`` at the gearbox input turning at
    ``w_t``, through both gear stages (their idle losses and efficiencies), less the road load and
    the brakes; never pulling a standing vehicle backwards."""
    p1 = _gear_out(t_in * w_t, w_t, eta1, a1, b1, c_pow, k_pow)
    p2 = _gear_out(p1, w_t / i1, eta2, a2, b2)
    f_dl = p2 / v if v > 0.05 else t_in * i_tot * eta1 * eta2 / r
    f_net = f_dl - f_road - f_brake
    if v <= 0.0 and f_net < 0.0:
        f_net = 0.0
    return f_net


@numba.njit(cache=True)
def _mechanics(v_ref, grade, p, phi_tab, psi_tab, xi_tab, t_floor, out):
    """Forward integration; ``out`` rows: speed, pump speed, motor torque, locked. ``t_floor``: the
    lowest (regenerating) motor torque the BMS allows at every step (-inf: no limit beyond the motor)."""
    (m, m_wheels, cr, g, aero, r, i1, eta1, a1, b1, i2, eta2, a2, b2, j_m, tc, nu, tc_turb, rho_d5,
     t_max, p_max, w_max, kp, ki, dt, on_w, off_w, debounce, slip, c_pow, k_pow, f_drag, v_drag) = p
    i_tot = i1 * i2
    v = 0.0
    w_p = 0.0
    locked = False
    timer = 0.0
    integ = 0.0
    for k in range(v_ref.shape[0]):
        gr = grade[k]
        cos_a = 1.0 / np.sqrt(1.0 + gr * gr)
        f_road = m * g * gr * cos_a + (cr * m * g * cos_a if v > 0.01 else 0.0) + aero * v * v \
            + (f_drag if v > v_drag else 0.0)  # a brake that drags above a speed (outside the vocabulary)
        err = v_ref[k] - v
        integ = min(max(integ + err * dt, -2.0), 2.0)
        m_eq = m + m_wheels + j_m * i_tot * i_tot / (r * r)
        f_dem = m_eq * (kp * err + ki * integ) + f_road
        if v_ref[k] <= 0.0 and v < 0.05:
            f_dem = min(f_dem, 0.0)
        w_m = i_tot * v / r * (1.0 + slip) if locked else w_p  # an engaged lockup that slips by `slip`
        t_env = min(t_max, p_max / max(abs(w_m), 1e-6)) if abs(w_m) <= w_max else 0.0
        t_cmd = f_dem * r / i_tot
        if t_cmd < 0.0 and not (locked and v > 1.0):
            t_cmd = 0.0  # no regeneration with the clutch open or near standstill
        t_m = min(max(t_cmd, -t_env), t_env)
        if t_m < 0.0:
            t_m = max(t_m, min(t_floor[k], 0.0))  # the BMS's charge limit: the rest to the brakes
        f_brake = max(-(f_dem - t_m * i_tot / r), 0.0) if f_dem < 0.0 else 0.0
        w_t = i_tot * v / r
        if locked:
            t_shaft = t_m - (tc + nu * w_m if w_m > 0.0 else 0.0) - (tc_turb if w_m > 0.0 else 0.0)
            # the clutch passes the torque at the turbine speed: the slip power t_shaft (w_m - w_t) is lost
            f_net = _net_force(t_shaft, w_t, v, f_road, f_brake, i_tot, r, i1, eta1, a1, b1, c_pow, k_pow, eta2, a2, b2)
            v = max(v + dt * f_net / m_eq, 0.0)
            w_p = i_tot * v / r
        else:
            t_pump, t_turb = _converter(w_p, w_t, phi_tab, psi_tab, xi_tab, rho_d5)
            t_f = tc + nu * w_p if w_p > 0.0 else 0.0
            w_p = max(w_p + dt * (t_m - t_f - t_pump) / j_m, 0.0)
            t_in = t_turb - (tc_turb if w_t > 0.0 else 0.0)
            f_net = _net_force(t_in, w_t, v, f_road, f_brake, i_tot, r, i1, eta1, a1, b1, c_pow, k_pow, eta2, a2, b2)
            v = max(v + dt * f_net / (m + m_wheels), 0.0)
        w_t = i_tot * v / r
        # lockup by turbine speed with a debounce
        if not locked:
            timer = timer + dt if w_t > on_w else 0.0
            if timer >= debounce:
                locked = True
                w_p = w_t  # the pump is pulled to the turbine (its kinetic energy difference is lost)
        elif w_t < off_w:
            locked = False
            timer = 0.0
        out[0, k] = v
        out[1, k] = w_p if not locked else w_t * (1.0 + slip)
        out[2, k] = t_m
        out[3, k] = 1.0 if locked else 0.0


def _mechanics_params(v: Vehicle, truth: VariantTruth, extra_aux: float = 0.0) -> np.ndarray:
    topo = topology(v)
    (_, g1), (_, g2) = topo.branches[0].stages
    tr = v.driveline.transmission
    tc = v.driveline.torque_converter
    eff = truth.effects
    j = truth.inertia_kgm2 if truth.inertia_kgm2 is not None else tr.inertia_kgm2
    c = (truth.coulomb_friction_Nm if truth.coulomb_friction_Nm is not None else tr.coulomb_friction_Nm) \
        + eff.get("coulomb_friction", 0.0)
    nu = (truth.viscous_friction_Nms if truth.viscous_friction_Nms is not None else tr.viscous_friction_Nms) \
        + eff.get("viscous_friction", 0.0)
    r = float(v.wheel_radius_m)
    m_pow, k_pow = truth.idle_loss_power
    w_ref = IDLE_LOSS_REFERENCE_RADPS
    return np.array([v.mass_kg, wheel_equivalent_mass_kg(v), v.rolling_resistance, v.gravity_mps2,
                     0.5 * v.air_density_kgm3 * v.frontal_area_m2 * v.drag_coefficient, r,
                     g1.ratio, g1.efficiency, g1.idle_loss_W_per_radps + eff.get("gearbox_idle_loss", 0.0),
                     g1.idle_loss_W_per_radps2, g2.ratio, g2.efficiency, g2.idle_loss_W_per_radps,
                     g2.idle_loss_W_per_radps2, j + v.motor.rotor_inertia_kgm2, c, nu, truth.turbine_friction_Nm,
                     tc.fluid_density_kgm3 * tc.pump_diameter_m ** 5, v.motor.max_torque_Nm, v.motor.max_power_W,
                     v.motor.max_speed_rpm / RADPS_TO_RPM, 0.8, 0.15, DT_S,
                     LOCK_ON_KMH * KMH * topo.ratio / r, LOCK_OFF_KMH * KMH * topo.ratio / r, LOCK_DEBOUNCE_S,
                     eff.get("lockup_slip", 0.0), m_pow * w_ref / w_ref ** k_pow, k_pow,
                     truth.brake_drag_N, truth.brake_drag_above_kmh * KMH], dtype=float)


# ----------------------------------------------------------------------------- battery

@numba.njit(cache=True)
def _r_cell(soc, temp, r_soc, r_temp, r_grid):
    """Cell resistance (mOhm) by bilinear lookup, clamped to the table."""
    ti = min(max(np.searchsorted(r_temp, temp) - 1, 0), r_temp.shape[0] - 2)
    si = min(max(np.searchsorted(r_soc, soc) - 1, 0), r_soc.shape[0] - 2)
    a = min(max((temp - r_temp[ti]) / (r_temp[ti + 1] - r_temp[ti]), 0.0), 1.0)
    c = min(max((soc - r_soc[si]) / (r_soc[si + 1] - r_soc[si]), 0.0), 1.0)
    return ((1 - a) * ((1 - c) * r_grid[ti, si] + c * r_grid[ti, si + 1])
            + a * ((1 - c) * r_grid[ti + 1, si] + c * r_grid[ti + 1, si + 1]))


FARADAY_C_PER_MOL = 96485.33212


@numba.njit(cache=True)
def _battery(power, p, ocv_soc, ocv_cell, r_soc, r_temp, r_grid, taus, rc_frac, out):
    """Pack from the demanded DC power (W, + = discharge); ``out`` rows: current, voltage, SOC, temperature.
    With an exchange current ``bv_i0`` > 0 the cells add a Butler-Volmer overpotential, linearised
    about the previous step's current (a 2 ms step)."""
    ns, npar, q_as, soc, temp, amb, c_th, r_th, r_scale, dt, bv_i0, bv_v_per_k = p
    v_rc = np.zeros(taus.shape[0])
    i_prev = 0.0
    for k in range(power.shape[0]):
        e = ns * np.interp(soc, ocv_soc, ocv_cell)
        r0 = ns / npar * r_scale * 1e-3 * _r_cell(soc, temp, r_soc, r_temp, r_grid)
        e_src = e - np.sum(v_rc)
        r_eff = r0
        if bv_i0 > 0.0:  # eta(i) ~ eta(i_prev) + eta'(i_prev) (i - i_prev)
            a = ns * bv_v_per_k * (temp + ZERO_C_IN_K)
            x = i_prev / npar / (2.0 * bv_i0)
            slope = a / np.sqrt(1.0 + x * x) / (2.0 * bv_i0 * npar)
            e_src = e_src - (a * np.arcsinh(x) - slope * i_prev)
            r_eff = r0 + slope
        disc = e_src * e_src - 4.0 * r_eff * power[k]
        i = (e_src - np.sqrt(max(disc, 0.0))) / (2.0 * r_eff)
        u = e_src - r_eff * i
        i_prev = i
        for j in range(taus.shape[0]):
            d = np.exp(-dt / taus[j])
            v_rc[j] = d * v_rc[j] + (1.0 - d) * rc_frac[j] * r0 * i
        heat = r0 * i * i + np.sum(v_rc * i)
        if bv_i0 > 0.0:
            heat += (e - np.sum(v_rc) - r0 * i - u) * i  # the overpotential's loss
        temp += dt * (heat - (temp - amb) / r_th) / c_th
        soc -= 100.0 * i * dt / q_as
        out[0, k] = i
        out[1, k] = u
        out[2, k] = soc
        out[3, k] = temp


def battery_series(power_W: np.ndarray, v: Vehicle, truth: VariantTruth, soc0: float, temp0: float, amb: float):
    """(current, voltage, SOC, temperature) of the variant pack for a DC power demand every DT_S."""
    b = v.battery
    eff = truth.effects
    q_as = b.capacity_Ah * (1.0 - eff.get("capacity_fade", 0.0)) * S_PER_H
    p = np.array([b.cells_in_series, b.cells_in_parallel, q_as, soc0, temp0, amb, THERMAL_J_PER_K, THERMAL_K_PER_W,
                  b.resistance_scale * (1.0 + eff.get("resistance_growth", 0.0)), DT_S, truth.bv_exchange_A,
                  2.0 * R_GAS_J_PER_MOL_K / FARADAY_C_PER_MOL])
    rc = eff.get("rc_polarisation", 0.0)
    taus = np.array(truth.rc_pairs[0] if rc else (1.0,), dtype=float)
    frac = np.full(len(taus), rc / len(taus) if rc else 0.0)
    out = np.empty((4, len(power_W)))
    _battery(np.asarray(power_W, float), p, np.asarray(b.ocv_soc_pct, float), np.asarray(b.ocv_cell_V, float),
             np.asarray(b.r_soc_pct, float), np.asarray(b.r_temperature_C, float), np.asarray(b.r_cell_mOhm, float),
             taus, frac, out)
    return out


# ----------------------------------------------------------------------------- the logger

def _means(x: np.ndarray, per: int) -> np.ndarray:
    n = len(x) // per
    return x[:n * per].reshape(n, per).mean(axis=1)


def _bms(current_logged: np.ndarray, dt: float, q_nom_Ah: float, soc0: float) -> np.ndarray:
    """The variant BMS: pure coulomb counting of its own (logged) current, nominal capacity."""
    return soc0 - 100.0 * np.concatenate([[0.0], np.cumsum(current_logged[:-1])]) * dt / (q_nom_Ah * S_PER_H)


def logger(sig: dict, v: Vehicle, truth: VariantTruth, soc0_true: float, amb: float, rng) -> dict:
    """What the variant's logger writes (100 ms means, noise, quantisation, dropped rows, empty cells)."""
    per = int(round(SAMPLE_S / DT_S))
    m = {k: _means(x, per) for k, x in sig.items()}
    n = len(m["v"])
    eff = truth.effects
    cur = m["i"] + eff.get("current_sensor_offset", 0.0)
    offset = rng.uniform(-truth.bms_offset_max_pct, truth.bms_offset_max_pct)
    bms = _bms(cur, SAMPLE_S, v.battery.capacity_Ah, soc0_true + offset)
    r = float(v.wheel_radius_m)
    cols = {"vehicle_speed_kmh": m["v"] * KMH_PER_MPS, "motor_speed_rpm": m["w"] * RADPS_TO_RPM,
            "motor_torque_Nm": m["t"], "lockup_clutch": (m["lock"] >= 0.5).astype(float),
            "battery_voltage_V": m["u"] * (1.0 + truth.voltage_gain), "battery_current_A": cur,
            "battery_soc_pct": np.clip(bms, 0.0, 100.0), "battery_temp_C": m["temp"],
            "wheel_speed_rpm": m["v"] / r * RADPS_TO_RPM,
            "grade_pct": 100.0 * m["grade"] * (1.0 + eff.get("grade_error", 0.0)) + truth.grade_bias_pct,
            "ambient_temp_C": np.full(n, float(amb))}
    moving = m["v"] > 0.02
    for name, arr in cols.items():
        if name in NOISE:
            arr = arr + rng.normal(0.0, NOISE[name], n)
            if name in ("vehicle_speed_kmh", "wheel_speed_rpm"):
                arr = np.where(moving, arr, 0.0)  # pulse encoders read 0 at a standstill
        if name in RESOLUTION:
            arr = np.round(arr / RESOLUTION[name]) * RESOLUTION[name]
        cols[name] = arr + 0.0
    t = np.round(np.arange(n) * SAMPLE_S + rng.normal(0.0, 0.002, n).clip(-0.01, 0.01), 3)
    keep = rng.random(n) >= 0.005
    keep[0] = True
    table = {"time_s": t[keep], **{c: cols[c][keep] for c in COLUMNS[1:]}}
    for _ in range(int(0.0002 * keep.sum() * len(COLUMNS))):
        table[COLUMNS[rng.integers(1, len(COLUMNS))]][rng.integers(1, int(keep.sum()))] = np.nan
    table["_bms_offset_pct"] = offset
    return table


# ----------------------------------------------------------------------------- logs

def _dc_power(v: Vehicle, truth: VariantTruth, t_m: np.ndarray, w: np.ndarray) -> np.ndarray:
    """DC power (W, + = discharge) of the motor through the loss map and inverter, plus the auxiliaries."""
    p_ac = EfficiencyMap.from_motor(v.motor).electrical_power_W(t_m, w)
    p_ac = np.where((w > 0.5) | (np.abs(t_m) > 1.0), p_ac, 0.0)
    p_dc = np.where(p_ac >= 0.0, p_ac / v.inverter_efficiency, p_ac * v.inverter_efficiency)
    return p_dc + (v.aux_power_W + truth.effects.get("auxiliary_load", 0.0)) / v.dcdc_efficiency


def drive_signals(v: Vehicle, truth: VariantTruth, segments: list[dict], repeat: int, soc0: float, temp0: float,
                  amb: float, passes: int = 8) -> dict:
    """Every DT_S: speed, pump speed, motor torque, clutch, grade, pack current, voltage, SOC, temperature.

    The BMS limits the charge current (``truth.bms_derating``: the vehicle file's
    ``battery.bms_limits`` at the pack's temperature and SOC, :func:`rigenergy.components.battery.
    bms_current_factors`): the mechanics are run again with a regeneration torque floor where the
    pack's current went beyond the limit (the rest of the braking goes to the friction brakes),
    until no step exceeds it by more than 0.1 A (at most ``passes`` runs)."""
    v_ref, grade = profile(segments, repeat)
    out = np.empty((4, len(v_ref)))
    t_floor = np.full(len(v_ref), -np.inf)
    params = _mechanics_params(v, truth)
    tc = v.driveline.torque_converter
    b = v.battery
    for _ in range(passes):
        _mechanics(v_ref, grade, params, np.asarray(tc.speed_ratio, float), np.asarray(tc.torque_ratio, float),
                   np.asarray(tc.capacity_factor, float), t_floor, out)
        speed, w, t_m, lock = out
        p_dc = _dc_power(v, truth, t_m, w)
        i, u, soc, temp = battery_series(p_dc, v, truth, soc0, temp0, amb)
        if not truth.bms_derating:
            break
        fc, _ = bat.bms_current_factors(b, soc, temp)
        i_lim = -fc * b.cell.max_charge_current_A * b.cells_in_parallel
        floored = np.isfinite(t_floor) & (t_m < 0.0) & (t_m <= t_floor + 1e-9)
        over = (i < i_lim - 0.1) & (t_m < 0.0)
        if not np.any(over | (floored & (i > i_lim + 0.1))):
            break
        # the regenerating torque scaled to the admissible charge power (with its aux share), both
        # ways where the floor already acts (the motor's losses make one scaling inexact)
        p_aux = (v.aux_power_W + truth.effects.get("auxiliary_load", 0.0)) / v.dcdc_efficiency
        share = np.clip((i_lim * u - p_aux) / np.minimum(p_dc - p_aux, -1e-9), 0.0, 2.0)
        t_floor = np.where(over | floored, np.minimum(t_m * share, 0.0), t_floor)
    return {"v": speed, "w": w, "t": t_m, "lock": lock, "grade": grade, "i": i, "u": u, "soc": soc, "temp": temp}


def bench_signals(v: Vehicle, truth: VariantTruth, duration_s: float, soc0: float, temp0: float, amb: float,
                  rng) -> dict:
    """A cycler drives the standing machine's pack: discharge pulses of 200-420 A for 10-60 s, rests of
    30-120 s, a charge pulse of 80-150 A now and then (the current is commanded, not a power)."""
    n = int(duration_s / DT_S)
    cur = np.zeros(n)
    k = int(60.0 / DT_S)
    while k < n:
        if rng.random() < 0.2:
            amp, dur = -rng.uniform(80.0, 150.0), rng.uniform(10.0, 40.0)
        else:
            amp, dur = rng.uniform(200.0, 420.0), rng.uniform(10.0, 60.0)
        m = int(dur / DT_S)
        cur[k:k + m] = amp
        k += m + int(rng.uniform(30.0, 120.0) / DT_S)
    cur = cur + (v.aux_power_W + truth.effects.get("auxiliary_load", 0.0)) / v.dcdc_efficiency / 600.0
    # a current source: run the pack with the power that gives this current (one fixed-point pass)
    e = v.battery.cells_in_series * np.interp(soc0, v.battery.ocv_soc_pct, v.battery.ocv_cell_V)
    i, u, soc, temp = battery_series(cur * e, v, truth, soc0, temp0, amb)
    for _ in range(2):
        i, u, soc, temp = battery_series(cur * u, v, truth, soc0, temp0, amb)
    z = np.zeros(n)
    return {"v": z, "w": z, "t": z, "lock": z, "grade": z, "i": i, "u": u, "soc": soc, "temp": temp}


#: The variant's log design (two logs like the evaluation's: a warm deep discharge with climbs and
#: launches, a cold drive), with its own segments; and a bench log.
DEEP = [{"speed_kmh": 8.0, "duration_s": 200, "grade_pct": 12.0, "accel_mps2": 0.35},
        {"speed_kmh": 0.0, "duration_s": 25, "grade_pct": 0.0, "accel_mps2": 0.6},
        {"speed_kmh": 7.0, "duration_s": 90, "grade_pct": -12.0, "accel_mps2": 0.3},
        {"speed_kmh": 0.0, "duration_s": 25, "grade_pct": 0.0, "accel_mps2": 0.6},
        {"speed_kmh": 10.0, "duration_s": 40, "grade_pct": 0.0, "accel_mps2": 0.7},
        {"speed_kmh": 3.0, "duration_s": 15, "grade_pct": 0.0, "accel_mps2": 0.5},
        {"speed_kmh": 0.0, "duration_s": 20, "grade_pct": 0.0, "accel_mps2": 0.8}]
COLD = [{"speed_kmh": 11.0, "duration_s": 40, "grade_pct": 0.0, "accel_mps2": 0.7},
        {"speed_kmh": 0.0, "duration_s": 20, "grade_pct": 0.0, "accel_mps2": 0.8},
        {"speed_kmh": 8.0, "duration_s": 70, "grade_pct": 9.0, "accel_mps2": 0.4},
        {"speed_kmh": 6.0, "duration_s": 60, "grade_pct": -9.0, "accel_mps2": 0.3},
        {"speed_kmh": 0.0, "duration_s": 25, "grade_pct": 0.0, "accel_mps2": 0.7}]
LOGS = {"va-deep": {"segments": DEEP, "repeat": 5, "soc0": 45.0, "temp0": 27.0, "amb": 15.0},
        "va-cold": {"segments": COLD, "repeat": 4, "soc0": 88.0, "temp0": 8.0, "amb": 1.0},
        "va-bench": {"bench_s": 1800.0, "soc0": 80.0, "temp0": 22.0, "amb": 20.0},
        # the cold drive just below freezing: the BMS derates the charge current (battery.bms_limits)
        "va-frozen": {"segments": COLD, "repeat": 4, "soc0": 80.0, "temp0": -8.0, "amb": -12.0}}


def make_variant_logs(truth: VariantTruth, seed: int, out_dir: str | Path, logs=("va-deep", "va-cold"),
                      vehicle_name: str = "test_vehicle", vehicles_dir: str | Path = "config/vehicles",
                      design: dict | None = None) -> dict:
    """Write ``manifest.yaml`` and one CSV per log of the variant rig; returns the truth record
    (BMS offsets per log included), which the pipeline never reads."""
    v = load_vehicle(Path(vehicles_dir) / f"{vehicle_name}.yaml")
    design = design or LOGS
    out_dir = Path(out_dir)
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(len(logs))]
    manifest = {"format_version": FORMAT_VERSION, "logs": []}
    record = {"seed": int(seed), "truth": {**truth.effects, "turbine_friction_Nm": truth.turbine_friction_Nm,
                                           "voltage_gain": truth.voltage_gain, "grade_bias_pct": truth.grade_bias_pct},
              "logs": {}}
    for lid, rng in zip(logs, rngs):
        d = design[lid]
        if "bench_s" in d:
            sig = bench_signals(v, truth, d["bench_s"], d["soc0"], d["temp0"], d["amb"], rng)
            desc = "battery bench: cycler current pulses, machine at a standstill"
        else:
            sig = drive_signals(v, truth, d["segments"], d["repeat"], d["soc0"], d["temp0"], d["amb"])
            desc = "variant rig drive"
        table = logger(sig, v, truth, d["soc0"], d["amb"], rng)
        record["logs"][lid] = {"bms_offset_pct": float(table.pop("_bms_offset_pct")), "end_soc_pct": float(sig["soc"][-1])}
        write_text(out_dir / f"{lid}.csv", csv_text(table, [f"logger: rigenergy variant rig (synthetic)", f"log: {lid}"]))
        manifest["logs"].append({"id": lid, "file": f"{lid}.csv", "vehicle": vehicle_name, "description": desc,
                                 "ambient_temp_C": float(d["amb"])})
    write_text(out_dir / MANIFEST_NAME, yaml.safe_dump(manifest, sort_keys=False))
    return record
