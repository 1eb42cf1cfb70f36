"""The compiled time loop of the dynamic (forward) model (:mod:`rigenergy.simulation.dynamic`).

One step of one parameter set is :func:`_step` (driver, vehicle controller, driveline, battery,
accumulation of the output interval's sums, integration, clutch), inlined into the time loop of
:func:`_run_one`; :func:`run_batch` runs the rows of a batch in parallel (``prange``) over the cores.

What a step costs (measured 2026-12-18, CPU time per step, one thread, see docs/model.md): now
about 70 ns, before about 185 ns, most of the difference numba's reference counting of the 18
arrays handed to the inlined step functions (an atomic increment and decrement per array and
step) and two heap allocations per open-converter step (numba's scalar ``np.interp`` in the
converter's torques, now :func:`rigenergy.numerics.interp.interp`). The time loop is
therefore compiled with ``_nrt=False`` (no reference counting; it allocates nothing: the sums'
buffer comes from :func:`run_batch`). Per-run constants (masses, the RC decay, the gear ratio) are
computed once per parameter set (:func:`_constants`) with the expressions the step used, and the
output interval is an inner loop of ``n_sub`` steps; the arithmetic of a step is unchanged, so the
results are bit-identical to the previous kernel.
"""

from __future__ import annotations

import numba
import numpy as np

from rigenergy.components import battery
from rigenergy.components import gears
from rigenergy.components.chassis import road_load_terms_N, wheel_force_N
from rigenergy.components import motor as motor_mod
from rigenergy.components import torque_converter as tcm
from rigenergy.numerics import jit
from rigenergy.numerics.interp import interp_scalar

jit.register()  # the component functions below are compiled into the kernel (numerics.jit)

# parameter columns of the kernel's parameter matrix
PARAMS = ("mass_kg", "air_density_kgm3", "frontal_area_m2", "drag_coefficient", "rolling_resistance", "gravity_mps2", "wheel_radius_m",
          "wheel_equivalent_mass_kg", "n_motors", "ratio1", "eta1", "idle1_a", "idle1_b", "ratio2", "eta2",
          "idle2_a", "idle2_b", "has_tc", "tc_rho_d5", "engage_mps", "disengage_mps", "j_motor_side_kgm2",
          "coulomb_Nm", "viscous_Nms", "t_max_Nm", "p_max_W", "w_max_radps", "kc", "ki", "kw", "c0",
          "eta_inv", "p_aux_W", "p_aux_bat_W", "n_series", "r_factor", "capacity_Ah", "soc0_pct",
          "i_discharge_max_A", "i_charge_max_A", "u_min_V", "u_max_V", "kp", "ki_driver", "feedforward",
          "soc_regen_max_pct", "brake_decel_mps2", "rc_r1_fraction", "rc_tau_s", "hysteresis_V", "hysteresis_rate_per_As",
          "low_soc_gain", "low_soc_knee_pct", "temp_coeff_per_K", "temp_reference_C", "thermal_capacity_J_per_K",
          "thermal_resistance_K_per_W", "ambient_C", "temperature0_C", "kickdown_accel_mps2", "kickdown_max_speed_mps")
_P = {name: i for i, name in enumerate(PARAMS)}
# integer column constants P_<NAME> (numba reads module globals as compile-time constants)
globals().update({f"P_{name.upper()}": i for name, i in _P.items()})

# recorded signals (means over each output interval unless noted)
SIGNALS = ("wheel_power_W", "brake_power_W", "inertia_power_W", "wheel_inertia_power_W", "aerodynamic_power_W",
           "rolling_power_W", "grade_power_W", "driveline_inertia_power_W", "loss_motor_W", "loss_inverter_W",
           "loss_transmission_friction_W", "loss_torque_converter_W", "loss_stage1_W", "loss_stage2_W",
           "loss_clutch_W", "aux_power_W", "loss_dcdc_W", "loss_battery_W", "battery_internal_power_W",
           "battery_power_W", "battery_current_A", "battery_voltage_V", "battery_ocv_V", "soc_pct",
           "soc_end_pct", "speed_mps", "speed_ref_mps", "accel_mps2", "grade", "motor_speed_radps",
           "motor_torque_Nm", "motor_electrical_power_W", "motor_mech_power_W", "lockup_engaged",
           "motor_torque_exceeded", "battery_current_exceeded", "turbine_speed_radps", "battery_temp_C",
           "battery_rc_voltage_V", "battery_hysteresis_state", "kickdown")
_S = {name: i for i, name in enumerate(SIGNALS)}
globals().update({f"S_{name.upper()}": i for name, i in _S.items()})
_NS = len(SIGNALS)

_tc_torques = tcm.torques_Nm
_gear_out = gears.output_power_W
_envelope = motor_mod.envelope_torque_Nm
_analytic_loss = motor_mod.analytic_loss_W
_low_soc_factor = battery.low_soc_resistance_factor
_temperature_factor = battery.temperature_resistance_factor


@numba.njit(cache=True, inline="always")
def _bilinear(x, y, xg, yg, z, xi, yi):
    """Bilinear lookup of z[i, j] = f(xg[i], yg[j]), clamped (scalar version for the kernel);
    ``xi``, ``yi``: the index grids ``np.arange(len) * 1.0`` (made once, not per step)."""
    nx = xg.shape[0]
    ny = yg.shape[0]
    fx = interp_scalar(x, xg, xi)
    fy = interp_scalar(y, yg, yi)
    if np.isnan(fx) or np.isnan(fy):  # int(NaN) would index anywhere (no bounds check here)
        return np.nan
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    a = fx - i
    c = fy - j
    return (1 - a) * ((1 - c) * z[i, j] + c * z[i, j + 1]) + a * ((1 - c) * z[i + 1, j] + c * z[i + 1, j + 1])


@numba.njit(cache=True, inline="always")
def _motor_loss(t, w, p, ts, tt, tz, has_table, tsi, tti):
    loss = _analytic_loss(t, w, p[P_KC], p[P_KI], p[P_KW], p[P_C0])
    if has_table and (t != 0.0 or w != 0.0):
        loss += _bilinear(abs(w), t, ts, tt, tz, tsi, tti)
    return loss


@numba.njit(cache=True, inline="always")
def _battery_state(p, soc, temp, hyst, v_rc, ocv_soc, ocv_cell, r_temp, r_soc, r_grid, r_temp_i, r_soc_i):
    """OCV, resistance, source voltage and the current and power limits of the pack at this step."""
    ocv = p[P_N_SERIES] * interp_scalar(soc, ocv_soc, ocv_cell)
    rb = p[P_R_FACTOR] * _bilinear(temp, soc, r_temp, r_soc, r_grid, r_temp_i, r_soc_i)  # bilinear R_cell(T, SOC)
    rb *= _low_soc_factor(soc, p[P_LOW_SOC_GAIN], p[P_LOW_SOC_KNEE_PCT])
    rb *= _temperature_factor(temp, p[P_TEMP_COEFF_PER_K], p[P_TEMP_REFERENCE_C])
    e_src = ocv + p[P_HYSTERESIS_V] * hyst - v_rc  # source voltage behind R0
    i_hi = min(p[P_I_DISCHARGE_MAX_A], (e_src - p[P_U_MIN_V]) / rb)
    i_lo = max(-p[P_I_CHARGE_MAX_A], (e_src - p[P_U_MAX_V]) / rb)
    p_hi = (e_src - rb * i_hi) * i_hi - p[P_P_AUX_BAT_W]
    p_lo = (e_src - rb * i_lo) * i_lo - p[P_P_AUX_BAT_W]
    return ocv, rb, e_src, i_hi, i_lo, p_hi, p_lo


@numba.njit(cache=True, inline="always")
def _torque_command(p, f_dem, v, w_p, locked, soc, hold, p_hi, p_lo, tc_phi, tc_psi):
    """The vehicle controller: the driver's force as motor torque, within the motor envelope and the
    battery's power limits; regeneration only with the clutch locked and below the regen SOC; the
    rest of a braking demand to the friction brakes. Returns (t_cmd, w_m, saturated, exceeded, f_brake)."""
    r = p[P_WHEEL_RADIUS_M]
    n_mot = p[P_N_MOTORS]
    i_tot = p[P_RATIO1] * p[P_RATIO2]
    eta_inv = p[P_ETA_INV]
    w_t_now = i_tot * v / r
    w_m = w_t_now if locked else w_p
    t_lim = _envelope(w_m, p[P_T_MAX_NM], p[P_P_MAX_W], p[P_W_MAX_RADPS])
    t_cmd = f_dem * r / (i_tot * n_mot)
    if not locked:
        # the controller knows the converter multiplies torque by psi(phi) while open
        phi = min(w_t_now / w_p, 1.0) if w_p > 1e-6 else 0.0
        t_cmd = t_cmd / interp_scalar(phi, tc_phi, tc_psi)
    saturated = False
    exceeded = 0.0
    if t_cmd > t_lim:
        t_cmd = t_lim
        saturated = True
        exceeded = 1.0
    # battery power limits -> torque limits
    if w_m > 1e-6:
        t_bat_hi = p_hi * eta_inv / (n_mot * w_m)
        if t_cmd > t_bat_hi:
            t_cmd = max(t_bat_hi, 0.0)
            saturated = True
    if t_cmd < 0.0:
        t_neg = -t_lim
        if (not locked) or soc >= p[P_SOC_REGEN_MAX_PCT]:
            t_neg = 0.0
        if w_m > 1e-6:
            t_neg = max(t_neg, min(p_lo / (eta_inv * n_mot * w_m), 0.0))
        else:
            t_neg = 0.0
        t_cmd_dem = t_cmd
        t_cmd = max(t_cmd, t_neg)
        f_brake = -min(p[P_BRAKE_DECEL_MPS2] * p[P_MASS_KG], (t_cmd - t_cmd_dem) * i_tot * n_mot / r)
    else:
        f_brake = 0.0
    if hold:
        t_cmd = 0.0
    return t_cmd, w_m, saturated, exceeded, f_brake


@numba.njit(cache=True, inline="always")
def _driveline(p, t_cmd, w_m, w_p, v, locked, tc_phi, tc_psi, tc_xi):
    """Shaft torques through the clutch or the open converter and the two gear stages to the wheel.
    Returns (f_dl, w_t, dw_p, p_fric, loss_tc, p_dl_inertia, p1_in, p1_out, p2_out)."""
    r = p[P_WHEEL_RADIUS_M]
    n_mot = p[P_N_MOTORS]
    i1 = p[P_RATIO1]
    i_tot = i1 * p[P_RATIO2]
    eta1 = p[P_ETA1]
    eta2 = p[P_ETA2]
    j_ms = p[P_J_MOTOR_SIDE_KGM2]
    w_t = i_tot * v / r
    loss_tc = 0.0
    p_fric = 0.0
    p_dl_inertia = 0.0
    dw_p = 0.0
    if locked:
        t_fric = p[P_COULOMB_NM] + p[P_VISCOUS_NMS] * w_m if w_m > 0.0 else 0.0
        t_shaft = t_cmd - t_fric
        p_fric = t_fric * w_m
    else:
        t_fric = p[P_COULOMB_NM] + p[P_VISCOUS_NMS] * w_p if w_p > 0.0 else 0.0
        t_pump, t_turb = _tc_torques(w_p, w_t, tc_phi, tc_psi, tc_xi, p[P_TC_RHO_D5])
        dw_p = (t_cmd - t_fric - t_pump) / j_ms
        p_fric = t_fric * w_p
        loss_tc = t_pump * w_p - t_turb * w_t
        p_dl_inertia = j_ms * dw_p * w_p
        t_shaft = t_turb
    p1_in = t_shaft * (w_m if locked else w_t)
    if v > 1e-9:
        w1 = w_m if locked else w_t
        p1_out = _gear_out(p1_in, w1, eta1, p[P_IDLE1_A], p[P_IDLE1_B])
        p2_out = _gear_out(p1_out, w1 / i1, eta2, p[P_IDLE2_A], p[P_IDLE2_B])
        f_dl = n_mot * p2_out / v
    else:
        eff = eta1 * eta2 if t_shaft > 0.0 else 1.0 / (eta1 * eta2)
        f_dl = n_mot * t_shaft * i_tot * eff / r
        p1_out = 0.0
        p2_out = 0.0
    return f_dl, w_t, dw_p, p_fric, loss_tc, p_dl_inertia, p1_in, p1_out, p2_out


@numba.njit(cache=True, inline="always")
def _battery_current(e_src, rb, p_bat, v_rc, hyst, hysteresis_v, i_hi, i_lo):
    """Pack current for the battery power (quadratic of the OCV-R model) and its losses: R0 I^2,
    the RC branch (v_rc I) and the hysteresis voltage, so that OCV I = P + loss. Returns
    (current, loss, 1.0 if beyond the pack's limits else 0.0)."""
    disc = e_src * e_src - 4.0 * rb * p_bat
    cur_exc = 0.0
    if disc < 0.0:
        disc = 0.0
        cur_exc = 1.0
    cur = 2.0 * p_bat / (e_src + np.sqrt(disc))
    loss_bat = cur * cur * rb + v_rc * cur - hysteresis_v * hyst * cur
    if cur > i_hi + 1e-9 or cur < i_lo - 1e-9:
        cur_exc = 1.0
    return cur, loss_bat, cur_exc


@numba.njit(cache=True, inline="always")
def _accumulate_mechanical(acc, p, m_dl, v, dv, f_aero, f_roll, f_grade, f_brake, locked, p_dl_inertia, p_fric,
                           loss_tc, p1_in, p1_out, p2_out):
    """Add this step's road-load, inertia and driveline powers to the output interval's sums
    (``m_dl``: :func:`_driveline_mass`, computed once per run)."""
    m = p[P_MASS_KG]
    m_wh = p[P_WHEEL_EQUIVALENT_MASS_KG]
    n_mot = p[P_N_MOTORS]
    m_open = m + m_wh
    acc[S_AERODYNAMIC_POWER_W] += f_aero * v
    acc[S_ROLLING_POWER_W] += f_roll * v
    acc[S_GRADE_POWER_W] += f_grade * v
    acc[S_BRAKE_POWER_W] += f_brake * v
    acc[S_INERTIA_POWER_W] += m * dv * v
    acc[S_WHEEL_INERTIA_POWER_W] += m_wh * dv * v
    acc[S_DRIVELINE_INERTIA_POWER_W] += (m_dl * dv * v) if locked else p_dl_inertia
    acc[S_WHEEL_POWER_W] += (wheel_force_N(m_open * dv, (f_aero, f_roll, f_grade)) * v
                             + ((m_dl * dv * v) if locked else 0.0))
    acc[S_LOSS_TRANSMISSION_FRICTION_W] += n_mot * p_fric
    acc[S_LOSS_TORQUE_CONVERTER_W] += loss_tc
    acc[S_LOSS_STAGE1_W] += n_mot * (p1_in - p1_out) if v > 1e-9 else 0.0
    acc[S_LOSS_STAGE2_W] += n_mot * (p1_out - p2_out) if v > 1e-9 else 0.0


@numba.njit(cache=True, inline="always")
def _accumulate_electrical(acc, p, pe, p_dc, t_cmd, w_m, loss_bat, ocv, cur, p_bat, e_src, rb, temp, v_rc, hyst):
    """Add this step's motor, inverter, DC-DC and battery quantities to the output interval's sums."""
    n_mot = p[P_N_MOTORS]
    acc[S_LOSS_MOTOR_W] += pe - n_mot * t_cmd * w_m
    acc[S_LOSS_INVERTER_W] += p_dc - pe
    acc[S_AUX_POWER_W] += p[P_P_AUX_W]
    acc[S_LOSS_DCDC_W] += p[P_P_AUX_BAT_W] - p[P_P_AUX_W]
    acc[S_LOSS_BATTERY_W] += loss_bat
    acc[S_BATTERY_INTERNAL_POWER_W] += ocv * cur
    acc[S_BATTERY_POWER_W] += p_bat
    acc[S_BATTERY_CURRENT_A] += cur
    acc[S_BATTERY_VOLTAGE_V] += e_src - rb * cur
    acc[S_BATTERY_TEMP_C] += temp
    acc[S_BATTERY_RC_VOLTAGE_V] += v_rc
    acc[S_BATTERY_HYSTERESIS_STATE] += hyst
    acc[S_BATTERY_OCV_V] += ocv
    acc[S_MOTOR_TORQUE_NM] += t_cmd
    acc[S_MOTOR_ELECTRICAL_POWER_W] += pe
    acc[S_MOTOR_MECH_POWER_W] += n_mot * t_cmd * w_m


@numba.njit(cache=True, inline="always")
def _driveline_mass(p):
    """The motor-side inertia reflected to the wheel radius as a mass (clutch locked)."""
    i_tot = p[P_RATIO1] * p[P_RATIO2]
    r = p[P_WHEEL_RADIUS_M]
    return p[P_N_MOTORS] * p[P_J_MOTOR_SIDE_KGM2] * i_tot * i_tot / (r * r)


@numba.njit(cache=True, inline="always")
def _battery_step(p, soc, v_rc, hyst, temp, cur, rb, loss_bat, dt, rc_decay):
    """Integrate the battery's states over one step: SOC, RC voltage, hysteresis, temperature."""
    soc -= 100.0 * cur * dt / (3600.0 * p[P_CAPACITY_AH])
    if p[P_RC_R1_FRACTION] > 0.0:
        v_rc = v_rc * rc_decay + p[P_RC_R1_FRACTION] * rb * cur * (1.0 - rc_decay)
    if p[P_HYSTERESIS_V] > 0.0 and cur != 0.0:
        target = -1.0 if cur > 0.0 else 1.0
        hyst += min(p[P_HYSTERESIS_RATE_PER_AS] * abs(cur) * dt, 1.0) * (target - hyst)
    if p[P_THERMAL_CAPACITY_J_PER_K] > 0.0:
        temp += dt * (loss_bat - (temp - p[P_AMBIENT_C]) / p[P_THERMAL_RESISTANCE_K_PER_W]) / p[P_THERMAL_CAPACITY_J_PER_K]
    return soc, v_rc, hyst, temp


@numba.njit(cache=True, inline="always")
def _clutch_step(p, acc, locked, kick, v_new, w_p, ar, dt):
    """The lockup clutch after the step: kickdown, opening below the disengage speed, engagement with
    angular momentum conserved (its kinetic-energy loss booked as the clutch loss).
    Returns (locked, kick, v_new, w_p)."""
    r = p[P_WHEEL_RADIUS_M]
    i_tot = p[P_RATIO1] * p[P_RATIO2]
    kd = p[P_KICKDOWN_ACCEL_MPS2]
    kick = kd > 0.0 and v_new < p[P_KICKDOWN_MAX_SPEED_MPS] and (ar > kd or (kick and ar > 0.5 * kd))
    if locked and (v_new < p[P_DISENGAGE_MPS] or kick):
        locked = False
    elif (not locked) and v_new >= p[P_ENGAGE_MPS] and not kick:
        j_veh = (p[P_MASS_KG] + p[P_WHEEL_EQUIVALENT_MASS_KG]) * r * r / (i_tot * i_tot)
        w_t_new = i_tot * v_new / r
        w_c, e_c = tcm_lockup(p[P_J_MOTOR_SIDE_KGM2], w_p, j_veh, w_t_new)
        v_old = v_new
        w_p_old = w_p
        w_p = w_c
        v_new = w_c * r / i_tot
        locked = True
        # the speed jump moves kinetic energy between the pump side and the vehicle: each side's
        # change is booked on its own inertia term, the difference (the loss) on the clutch
        de_v = 0.5 * (v_new * v_new - v_old * v_old) / dt
        acc[S_LOSS_CLUTCH_W] += e_c / dt
        acc[S_INERTIA_POWER_W] += p[P_MASS_KG] * de_v
        acc[S_WHEEL_INERTIA_POWER_W] += p[P_WHEEL_EQUIVALENT_MASS_KG] * de_v
        acc[S_DRIVELINE_INERTIA_POWER_W] += 0.5 * p[P_J_MOTOR_SIDE_KGM2] * (w_c * w_c - w_p_old * w_p_old) / dt
        acc[S_WHEEL_POWER_W] += (p[P_MASS_KG] + p[P_WHEEL_EQUIVALENT_MASS_KG]) * de_v
    return locked, kick, v_new, w_p


tcm_lockup = tcm.lockup_engagement


@numba.njit(cache=True, inline="always")
def _constants(p, dt):
    """Per-run constants of one parameter set (the masses, the RC decay over a step, the total
    gear ratio, whether a converter is fitted), unpacked by :func:`_step`."""
    m = p[P_MASS_KG]
    m_dl = _driveline_mass(p)
    m_open = m + p[P_WHEEL_EQUIVALENT_MASS_KG]
    m_locked = m + p[P_WHEEL_EQUIVALENT_MASS_KG] + m_dl
    return (m_open, m_locked, m_dl, np.exp(-dt / p[P_RC_TAU_S]), p[P_RATIO1] * p[P_RATIO2], p[P_HAS_TC] > 0.5,
            p[P_FEEDFORWARD] > 0.5, m, p[P_AIR_DENSITY_KGM3], p[P_FRONTAL_AREA_M2], p[P_DRAG_COEFFICIENT],
            p[P_ROLLING_RESISTANCE], p[P_GRAVITY_MPS2], p[P_WHEEL_RADIUS_M], p[P_N_MOTORS], p[P_ETA_INV], p[P_KP],
            p[P_KI_DRIVER], p[P_P_AUX_BAT_W], p[P_HYSTERESIS_V])


@numba.njit(cache=True, inline="always")
def _initial_state(p, v0):
    """The states at the start: (v, w_p, locked, kick, e_int, soc, v_rc, hyst, temp)."""
    i_tot = p[P_RATIO1] * p[P_RATIO2]
    locked = (not p[P_HAS_TC] > 0.5) or v0 >= p[P_ENGAGE_MPS]
    return v0, i_tot * v0 / p[P_WHEEL_RADIUS_M], locked, False, 0.0, p[P_SOC0_PCT], 0.0, 0.0, p[P_TEMPERATURE0_C]


@numba.njit(cache=True, inline="always")
def _step(p, c, s, first, vr, ar, gr, acc, out, k_out, dt, tc_phi, tc_psi, tc_xi, ocv_soc, ocv_cell, r_temp, r_soc,
          r_grid, r_temp_i, r_soc_i, ts, tt, tz, tsi, tti, has_table):
    """One step of ``dt`` for one parameter set: driver, controller, driveline and battery, this
    step's sums added to ``acc``; ``s`` the states (:func:`_initial_state`), ``c`` the constants
    (:func:`_constants`), ``first``: the first step of an output interval (its SOC is recorded);
    the tables as of :func:`tables` (passed one by one: a tuple unpacked per step costs reference counting).
    Returns the states after the step."""
    m_open, m_locked, m_dl, rc_decay, i_tot, has_tc, ff, m, rho, area, cd, cr, g, r, n_mot, eta_inv, kp, kid, \
        p_aux_bat, hyst_v = c
    v, w_p, locked, kick, e_int, soc, v_rc, hyst, temp = s
    f_aero, f_roll, f_grade = road_load_terms_N(v, gr, m, cr, rho, area, cd, g)
    # ---- driver (PI + anticipation)
    e = vr - v
    hold = vr <= 0.0 and v < 0.05
    f_ff = 0.0
    if ff:
        f_ff = wheel_force_N(m_locked * ar, road_load_terms_N(vr, gr, m, cr, rho, area, cd, g))
    f_dem = f_ff + kp * e + kid * e_int
    if hold:
        f_dem = 0.0
        e_int = 0.0
    # ---- controller, driveline, vehicle
    ocv, rb, e_src, i_hi, i_lo, p_hi, p_lo = _battery_state(p, soc, temp, hyst, v_rc, ocv_soc, ocv_cell,
                                                            r_temp, r_soc, r_grid, r_temp_i, r_soc_i)
    t_cmd, w_m, saturated, exceeded, f_brake = _torque_command(p, f_dem, v, w_p, locked, soc, hold, p_hi, p_lo,
                                                               tc_phi, tc_psi)
    f_dl, w_t, dw_p, p_fric, loss_tc, p_dl_inertia, p1_in, p1_out, p2_out = _driveline(
        p, t_cmd, w_m, w_p, v, locked, tc_phi, tc_psi, tc_xi)
    f_net = f_dl + f_brake - f_aero - f_roll - f_grade
    if v <= 0.0 and f_net < 0.0:
        f_net = 0.0  # held at rest by the brakes
    m_eq = m_locked if locked else m_open
    dv = f_net / m_eq
    # ---- electrical
    pe = n_mot * (t_cmd * w_m + _motor_loss(t_cmd, w_m, p, ts, tt, tz, has_table, tsi, tti))
    p_dc = pe / eta_inv if pe >= 0.0 else pe * eta_inv
    p_bat = p_dc + p_aux_bat
    cur, loss_bat, cur_exc = _battery_current(e_src, rb, p_bat, v_rc, hyst, hyst_v, i_hi, i_lo)
    # ---- accumulate this step (powers at the step's state)
    _accumulate_mechanical(acc, p, m_dl, v, dv, f_aero, f_roll, f_grade, f_brake, locked, p_dl_inertia, p_fric,
                           loss_tc, p1_in, p1_out, p2_out)
    _accumulate_electrical(acc, p, pe, p_dc, t_cmd, w_m, loss_bat, ocv, cur, p_bat, e_src, rb, temp, v_rc, hyst)
    acc[S_KICKDOWN] += 1.0 if kick else 0.0
    acc[S_SPEED_MPS] += v
    acc[S_SPEED_REF_MPS] += vr
    acc[S_ACCEL_MPS2] += dv
    acc[S_GRADE] += gr
    acc[S_MOTOR_SPEED_RADPS] += w_m
    acc[S_LOCKUP_ENGAGED] += 1.0 if locked else 0.0
    acc[S_MOTOR_TORQUE_EXCEEDED] += exceeded
    acc[S_BATTERY_CURRENT_EXCEEDED] += cur_exc
    acc[S_TURBINE_SPEED_RADPS] += w_t
    if first:
        out[k_out, S_SOC_PCT] = soc
    # ---- integrate
    if not saturated and not hold:
        e_int += e * dt
    soc, v_rc, hyst, temp = _battery_step(p, soc, v_rc, hyst, temp, cur, rb, loss_bat, dt, rc_decay)
    v_new = v + dv * dt
    if v_new < 0.0:
        v_new = 0.0
    if locked:
        w_p = i_tot * v_new / r
    else:
        w_p = max(w_p + dw_p * dt, 0.0)
    if has_tc:
        locked, kick, v_new, w_p = _clutch_step(p, acc, locked, kick, v_new, w_p, ar, dt)
    return v_new, w_p, locked, kick, e_int, soc, v_rc, hyst, temp


@numba.njit(cache=True, inline="always")
def _flush(acc, out, k_out, soc, n_sub):
    """Close output interval ``k_out``: the means of the sums (the SOC row holds its first step's SOC)."""
    for s in range(_NS):
        if s != S_SOC_PCT:
            out[k_out, s] = acc[s] / n_sub
        acc[s] = 0.0
    out[k_out, S_SOC_END_PCT] = soc


@numba.njit(cache=True, _nrt=False)
def _run_one(p, v_ref, a_ref, grade, dt, n_sub, tab, out, acc):
    """One parameter set over the cycle (``out``: one row per output interval of ``n_sub`` steps;
    ``acc``: zeros, the interval's sums). Compiled without numba's reference counting (``_nrt=False``:
    it allocates nothing): with it, every array handed to the inlined step is incref'd and decref'd
    per step, 36 atomic operations."""
    (tc_phi, tc_psi, tc_xi, ocv_soc, ocv_cell, r_temp, r_soc, r_grid, r_temp_i, r_soc_i, ts, tt, tz, tsi, tti,
     has_table) = tab
    c = _constants(p, dt)
    s = _initial_state(p, v_ref[0])
    for k_out in range(out.shape[0]):
        for j in range(n_sub):
            k = k_out * n_sub + j
            s = _step(p, c, s, j == 0, v_ref[k], a_ref[k], grade[k], acc, out, k_out, dt, tc_phi, tc_psi, tc_xi,
                      ocv_soc, ocv_cell, r_temp, r_soc, r_grid, r_temp_i, r_soc_i, ts, tt, tz, tsi, tti, has_table)
        _flush(acc, out, k_out, s[5], n_sub)


@numba.njit(parallel=True, cache=True)
def run_batch(P, v_ref, a_ref, grade, dt, n_sub, tab, out):
    """Every row of ``P`` over the cycle into ``out`` (B, n_out, n_signals), rows in parallel."""
    acc = np.zeros((P.shape[0], _NS))
    for b in numba.prange(P.shape[0]):
        _run_one(P[b], v_ref, a_ref, grade, dt, n_sub, tab, out[b], acc[b])


def tables(tc_phi, tc_psi, tc_xi, ocv_soc, ocv_cell, r_temp, r_soc, r_grid, ts, tt, tz, has_table):
    """The kernel's lookup tables as one tuple (float arrays, the index grids of the bilinear lookups)."""
    f = lambda a: np.ascontiguousarray(a, dtype=float)
    idx = lambda a: np.arange(len(a)) * 1.0
    return (f(tc_phi), f(tc_psi), f(tc_xi), f(ocv_soc), f(ocv_cell), f(r_temp), f(r_soc), f(r_grid), idx(r_temp),
            idx(r_soc), f(ts), f(tt), f(tz), idx(ts), idx(tt), bool(has_table))
