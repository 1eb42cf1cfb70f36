"""The compiled engine of the quasi-static model (:func:`rigenergy.simulation.qss.simulate_qss` with
``engine="compiled"``): one pass over the cycle per parameter set, sample after sample.

The numpy engine solves the coupling between SOC and battery current (OCV and R depend on SOC)
by a fixed point of whole-cycle passes, stopped at ``soc_tol_pct``. Here the SOC at the start of
sample k is known when sample k is computed (coulomb counting of the currents before it), so one
pass gives the exact solution of the same equations: every sample is the numpy engine's final
pass evaluated at the converged SOC (the same branch, converter, envelope, regeneration and BMS
limits, the same bisection of the regen torque where the pack cannot take the power). The two
engines therefore agree to within the numpy engine's SOC tolerance (docs/model.md).

Every equation is a component function compiled into the kernel (``rigenergy.numerics.jit``);
this module holds only the order of the calculation (that of :mod:`rigenergy.simulation.qss`).
It imports numba: it is imported only when the compiled engine is asked for.
"""

from __future__ import annotations

import numba
import numpy as np

from rigenergy.components import battery as bat
from rigenergy.components import gears
from rigenergy.components import motor as motor_mod
from rigenergy.components import torque_converter as tcm
from rigenergy.components.chassis import road_load_terms_N, wheel_force_N
from rigenergy.components.power_electronics import dc_power_W
from rigenergy.numerics import jit
from rigenergy.numerics.interp import interp_scalar
from rigenergy.simulation.dynamic_kernel import _bilinear

jit.register()  # the component functions below are compiled into the kernel (numerics.jit)

# per-row parameter columns (one row per parameter set of a batch)
PARAMS = ("mass_kg", "rolling_resistance", "air_density_kgm3", "frontal_area_m2", "drag_coefficient",
          "gravity_mps2", "wheel_radius_m", "wheel_equivalent_mass_kg", "n_stages",
          "s1_ratio", "s1_eta", "s1_idle_a", "s1_idle_b", "s2_ratio", "s2_eta", "s2_idle_a", "s2_idle_b",
          "branch_ratio", "has_tc", "engage_mps", "tc_rho_d5", "j_motor_side_kgm2", "central",
          "coulomb_Nm", "viscous_Nms", "t_max_Nm", "p_max_W", "w_max_radps", "kc", "ki", "kw", "c0",
          "eta_inv", "p_aux_bat_W", "n_series", "n_parallel", "r_factor", "capacity_Ah", "soc0_pct",
          "soc_regen_max_pct", "fc_temperature", "fd_temperature", "i_discharge_cell_A", "i_charge_cell_A",
          "u_min_cell_V", "u_max_cell_V")
_P = {name: i for i, name in enumerate(PARAMS)}
# the column numbers as module constants (numba reads them as compile-time constants)
(P_MASS_KG, P_ROLLING_RESISTANCE, P_AIR_DENSITY_KGM3, P_FRONTAL_AREA_M2, P_DRAG_COEFFICIENT, P_GRAVITY_MPS2,
 P_WHEEL_RADIUS_M, P_WHEEL_EQUIVALENT_MASS_KG, P_N_STAGES, P_S1_RATIO, P_S1_ETA, P_S1_IDLE_A, P_S1_IDLE_B,
 P_S2_RATIO, P_S2_ETA, P_S2_IDLE_A, P_S2_IDLE_B, P_BRANCH_RATIO, P_HAS_TC, P_ENGAGE_MPS, P_TC_RHO_D5,
 P_J_MOTOR_SIDE_KGM2, P_CENTRAL, P_COULOMB_NM, P_VISCOUS_NMS, P_T_MAX_NM, P_P_MAX_W, P_W_MAX_RADPS, P_KC, P_KI,
 P_KW, P_C0, P_ETA_INV, P_P_AUX_BAT_W, P_N_SERIES, P_N_PARALLEL, P_R_FACTOR, P_CAPACITY_AH, P_SOC0_PCT,
 P_SOC_REGEN_MAX_PCT, P_FC_TEMPERATURE, P_FD_TEMPERATURE, P_I_DISCHARGE_CELL_A, P_I_CHARGE_CELL_A, P_U_MIN_CELL_V,
 P_U_MAX_CELL_V) = range(len(PARAMS))

# the series the kernel writes (the others are cycle-level or constant and made by the caller)
SERIES = ("wheel_power_W", "brake_power_W", "inertia_power_W", "wheel_inertia_power_W", "aerodynamic_power_W",
          "rolling_power_W", "grade_power_W", "driveline_inertia_power_W", "loss_motor_W", "loss_inverter_W",
          "loss_transmission_friction_W", "loss_torque_converter_W", "loss_stage1_W", "loss_stage2_W",
          "loss_battery_W", "battery_internal_power_W", "battery_power_W", "battery_current_A",
          "battery_voltage_V", "battery_ocv_V", "soc_pct", "soc_end_pct", "motor_speed_radps", "motor_torque_Nm",
          "motor_electrical_power_W", "motor_mech_power_W", "lockup_engaged", "motor_torque_exceeded",
          "battery_current_exceeded")
_S = {name: i for i, name in enumerate(SERIES)}
(S_WHEEL_POWER_W, S_BRAKE_POWER_W, S_INERTIA_POWER_W, S_WHEEL_INERTIA_POWER_W, S_AERODYNAMIC_POWER_W,
 S_ROLLING_POWER_W, S_GRADE_POWER_W, S_DRIVELINE_INERTIA_POWER_W, S_LOSS_MOTOR_W, S_LOSS_INVERTER_W,
 S_LOSS_TRANSMISSION_FRICTION_W, S_LOSS_TORQUE_CONVERTER_W, S_LOSS_STAGE1_W, S_LOSS_STAGE2_W, S_LOSS_BATTERY_W,
 S_BATTERY_INTERNAL_POWER_W, S_BATTERY_POWER_W, S_BATTERY_CURRENT_A, S_BATTERY_VOLTAGE_V, S_BATTERY_OCV_V,
 S_SOC_PCT, S_SOC_END_PCT, S_MOTOR_SPEED_RADPS, S_MOTOR_TORQUE_NM, S_MOTOR_ELECTRICAL_POWER_W, S_MOTOR_MECH_POWER_W,
 S_LOCKUP_ENGAGED, S_MOTOR_TORQUE_EXCEEDED, S_BATTERY_CURRENT_EXCEEDED) = range(len(SERIES))

# per-branch scratch fields (one sample)
F_P_T, F_W_M, F_T_INERTIA, F_T_FRIC, F_T_MOTOR, F_T_LIMIT, F_T_USED, F_P_E, F_P_DC, F_W_IN1, F_W_IN2 = range(11)
N_FIELDS = 11

_analytic_loss = motor_mod.analytic_loss_W
_envelope = motor_mod.envelope_torque_Nm


@numba.njit(cache=True, inline="always")
def _put(out, slot, s, r, k, value):
    j = slot[s]
    if j >= 0:
        out[j, r, k] = value


@numba.njit(cache=True, inline="always")
def _electrical_W(t, w, p, mt):
    """Motor electrical power T w + P_loss (:meth:`EfficiencyMap.electrical_power_W`, analytic loss
    plus the tabulated one)."""
    ts, tt, tz, tsi, tti, has_table = mt
    loss = _analytic_loss(t, w, p[P_KC], p[P_KI], p[P_KW], p[P_C0])
    if has_table and (t != 0.0 or w != 0.0):
        loss += _bilinear(abs(w), t, ts, tt, tz, tsi, tti)
    return t * w + loss


@numba.njit(cache=True, inline="always")
def _dc_W(t, w, p, mt):
    return dc_power_W(_electrical_W(t, w, p, mt), p[P_ETA_INV])


@numba.njit(cache=True, inline="always")
def _bisect_torque(lo, hi, w, target, p, mt):
    """:func:`rigenergy.simulation.qss._bisect_torque` for one sample: the torque in [lo, hi] whose
    DC power meets ``target`` (40 halvings)."""
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _dc_W(mid, w, p, mt) > target:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@numba.njit(cache=True, inline="always")
def _backward_branch(p, share, sc, v, acc, moving, locked, p_wheel, w_wheel, tc):
    """One branch backward from its share of the wheel power to the motor shaft
    (:func:`rigenergy.simulation.qss._backward_branch`); fills the branch's scratch row ``sc``."""
    pw = share * p_wheel
    w = w_wheel
    for i in range(int(p[P_N_STAGES]) - 1, -1, -1):  # wheel side first
        c = P_S1_RATIO + 4 * i
        w_in = gears.input_speed_radps(w, p[c])
        p_in = gears.input_power_W(pw, w_in, p[c + 1], p[c + 2], p[c + 3])
        pw = p_in if moving else 0.0
        w = w_in
        sc[F_W_IN1 + i] = w_in
    w_t = w
    t_shaft = pw / w_t if w_t > 0 else 0.0
    w_m = w_t
    if p[P_HAS_TC] != 0.0 and not locked and moving:
        w_m, t_shaft, _ = tcm.pump_point(t_shaft, w_t, p[P_TC_RHO_D5], tc[0], tc[1], tc[2], tc[3], tc[4])
    alpha_m = p[P_BRANCH_RATIO] * acc / p[P_WHEEL_RADIUS_M]
    t_inertia = p[P_J_MOTOR_SIDE_KGM2] * alpha_m * (1.0 if moving else 0.0)
    t_fric = 0.0
    if p[P_CENTRAL] != 0.0 and w_m > 0:
        t_fric = p[P_COULOMB_NM] + p[P_VISCOUS_NMS] * w_m
    sc[F_P_T] = pw
    sc[F_W_M] = w_m
    sc[F_T_INERTIA] = t_inertia
    sc[F_T_FRIC] = t_fric
    sc[F_T_MOTOR] = t_shaft + t_inertia + t_fric
    sc[F_T_LIMIT] = _envelope(w_m, p[P_T_MAX_NM], p[P_P_MAX_W], p[P_W_MAX_RADPS])


@numba.njit(cache=True, inline="always")
def _battery_at(soc, p, bt):
    """(OCV, R) of the pack at ``soc`` (:func:`battery.ocv_V`, :func:`battery.resistance_function`)."""
    ocv = p[P_N_SERIES] * interp_scalar(soc, bt[0], bt[1])
    rr = p[P_R_FACTOR] * interp_scalar(soc, bt[2], bt[3])
    return ocv, rr


@numba.njit(cache=True, inline="always")
def _limits_at(soc, ocv, rr, p, bt, has_bms_soc):
    """(I_min, I_max) of :func:`battery.current_limits_A` with the BMS's derating at ``soc``."""
    fc = p[P_FC_TEMPERATURE]
    fd = p[P_FD_TEMPERATURE]
    if has_bms_soc:
        fc, fd = bat.bms_soc_factors(fc, fd, soc, bt[4], bt[5], bt[6])
    return bat.pack_current_limits_A(ocv, rr, fc, fd, p[P_N_SERIES], p[P_N_PARALLEL], p[P_I_DISCHARGE_CELL_A],
                                     p[P_I_CHARGE_CELL_A], p[P_U_MIN_CELL_V], p[P_U_MAX_CELL_V])


@numba.njit(cache=True, inline="always")
def _charge_limit_at(soc, ocv, rr, p, bt, has_bms_soc):
    """I_min of :func:`_limits_at` alone."""
    fc = p[P_FC_TEMPERATURE]
    if has_bms_soc:
        fc, _ = bat.bms_soc_factors(fc, 1.0, soc, bt[4], bt[5], bt[6])
    return bat.pack_charge_limit_A(ocv, rr, fc, p[P_N_SERIES], p[P_N_PARALLEL], p[P_I_CHARGE_CELL_A],
                                   p[P_U_MAX_CELL_V])


@numba.njit(cache=True, inline="always")
def _motor_torques(p, shares, scr, allow, locked, mt):
    """Every branch's motor torque within its lower limit (envelope; no regeneration through an
    open converter or where it is not allowed) and its powers; returns the battery power."""
    p_bat = p[P_P_AUX_BAT_W]
    for ib in range(shares.shape[0]):
        sc = scr[ib]
        lo = -sc[F_T_LIMIT]
        coast = sc[F_T_INERTIA] + sc[F_T_FRIC]
        if p[P_HAS_TC] != 0.0 and not locked:
            lo = max(coast, lo)
        if not allow:
            lo = max(coast, lo)
        t_m = max(sc[F_T_MOTOR], lo)
        sc[F_T_USED] = t_m
        sc[F_P_E] = _electrical_W(t_m, sc[F_W_M], p, mt)
        sc[F_P_DC] = dc_power_W(sc[F_P_E], p[P_ETA_INV])
        p_bat = p_bat + sc[F_P_DC]
    return p_bat


@numba.njit(cache=True, inline="always")
def _limit_regen(p, shares, scr, p_min, mt):
    """:func:`rigenergy.simulation.qss._limit_regen` for one sample: raise the regen torque so that
    the battery takes ``p_min``, an equal DC share per branch; returns the battery power."""
    n = shares.shape[0]
    target = (p_min - p[P_P_AUX_BAT_W]) / n
    p_bat = p[P_P_AUX_BAT_W]
    for ib in range(n):
        sc = scr[ib]
        t_used = sc[F_T_USED]
        w = sc[F_W_M]
        t_new = _bisect_torque(t_used, 0.0, w, target, p, mt)
        t_m = max(t_new, t_used)
        sc[F_T_USED] = t_m
        sc[F_P_E] = _electrical_W(t_m, w, p, mt)
        sc[F_P_DC] = dc_power_W(sc[F_P_E], p[P_ETA_INV])
        p_bat = p_bat + sc[F_P_DC]
    return p_bat


@numba.njit(cache=True, inline="always")
def _forward(p, shares, scr, out, slot, r, k, v, moving, locked, p_wheel):
    """Brakes and per-component losses forward from the torques used
    (:func:`rigenergy.simulation.qss._forward_accounting`), written for sample ``k``."""
    l_motor = 0.0
    l_inv = 0.0
    l_fric = 0.0
    l_tc = 0.0
    l_st1 = 0.0
    l_st2 = 0.0
    p_dl = 0.0
    p_brake = 0.0
    p_el = 0.0
    p_mech = 0.0
    exceeded = False
    has_tc = p[P_HAS_TC] != 0.0
    for ib in range(shares.shape[0]):
        sc = scr[ib]
        t_m = sc[F_T_USED]
        w_m = sc[F_W_M]
        l_motor = l_motor + sc[F_P_E] - t_m * w_m
        l_inv = l_inv + sc[F_P_DC] - sc[F_P_E]
        l_fric = l_fric + sc[F_T_FRIC] * w_m
        p_dl = p_dl + sc[F_T_INERTIA] * w_m
        t_shaft = t_m - sc[F_T_INERTIA] - sc[F_T_FRIC]
        if has_tc:
            p_pump = t_shaft * w_m
            p_t = p_pump if locked else max(sc[F_P_T], 0.0)
            l_tc = l_tc + p_pump - p_t
        else:
            p_t = t_shaft * w_m
        pw = p_t
        for i in range(int(p[P_N_STAGES])):  # motor side first
            c = P_S1_RATIO + 4 * i
            p_out = gears.output_power_W(pw, sc[F_W_IN1 + i], p[c + 1], p[c + 2], p[c + 3])
            p_out = p_out if moving else 0.0
            if i == 0:
                l_st1 = l_st1 + pw - p_out
            else:
                l_st2 = l_st2 + pw - p_out
            pw = p_out
        braking = t_m > sc[F_T_MOTOR] + 1e-12
        if has_tc:
            braking = braking or (not locked and sc[F_P_T] < 0.0)
        if braking:
            p_brake = p_brake + (shares[ib] * p_wheel - pw)
        p_el = p_el + sc[F_P_E]
        p_mech = p_mech + t_m * w_m
        exceeded = exceeded or sc[F_T_MOTOR] > sc[F_T_LIMIT] + 1e-9
    _put(out, slot, S_BRAKE_POWER_W, r, k, p_brake)
    _put(out, slot, S_DRIVELINE_INERTIA_POWER_W, r, k, p_dl)
    _put(out, slot, S_LOSS_MOTOR_W, r, k, l_motor)
    _put(out, slot, S_LOSS_INVERTER_W, r, k, l_inv)
    _put(out, slot, S_LOSS_TRANSMISSION_FRICTION_W, r, k, l_fric)
    _put(out, slot, S_LOSS_TORQUE_CONVERTER_W, r, k, l_tc)
    _put(out, slot, S_LOSS_STAGE1_W, r, k, l_st1)
    _put(out, slot, S_LOSS_STAGE2_W, r, k, l_st2)
    _put(out, slot, S_MOTOR_SPEED_RADPS, r, k, scr[0, F_W_M])
    _put(out, slot, S_MOTOR_TORQUE_NM, r, k, scr[0, F_T_USED])
    _put(out, slot, S_MOTOR_ELECTRICAL_POWER_W, r, k, p_el)
    _put(out, slot, S_MOTOR_MECH_POWER_W, r, k, p_mech)
    _put(out, slot, S_LOCKUP_ENGAGED, r, k, 1.0 if locked else 0.0)
    _put(out, slot, S_MOTOR_TORQUE_EXCEEDED, r, k, 1.0 if exceeded else 0.0)


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def run_row(r, p, shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, scr, status):
    """Parameter set ``p`` (row ``r`` of the outputs) over the cycle; ``status``: (sample + 1, battery
    power, its limit) of the first sample the pack cannot deliver, else zeros."""
    charge = 0.0
    soc0 = p[P_SOC0_PCT]
    cap = p[P_CAPACITY_AH]
    soc = bat.coulomb_count_pct(soc0, charge, cap)
    for k in range(v_c.shape[0]):
        v = v_c[k]
        acc = a_c[k]
        grade = g_c[k]
        terms = road_load_terms_N(v, grade, p[P_MASS_KG], p[P_ROLLING_RESISTANCE], p[P_AIR_DENSITY_KGM3],
                                  p[P_FRONTAL_AREA_M2], p[P_DRAG_COEFFICIENT], p[P_GRAVITY_MPS2])
        f_inertia = p[P_MASS_KG] * acc
        f_wheel_inertia = p[P_WHEEL_EQUIVALENT_MASS_KG] * acc
        p_wheel = wheel_force_N(f_inertia + f_wheel_inertia, terms) * v
        w_wheel = v / p[P_WHEEL_RADIUS_M]
        moving = v > 0.0
        locked = True
        if p[P_HAS_TC] != 0.0:
            locked = v >= p[P_ENGAGE_MPS]
        for ib in range(shares.shape[0]):
            _backward_branch(p, shares[ib], scr[ib], v, acc, moving, locked, p_wheel, w_wheel, tc)
        # the battery at the SOC of the sample's start (`soc`: coulomb count of the currents before it)
        ocv, rr = _battery_at(soc, p, bt)
        allow = soc < p[P_SOC_REGEN_MAX_PCT] or not moving
        p_bat = _motor_torques(p, shares, scr, allow, locked, mt)
        if p_bat < 0.0:
            i_min = _charge_limit_at(soc, ocv, rr, p, bt, has_bms_soc)
            p_min = bat.power_at_current_W(ocv, rr, i_min)
            if p_bat < p_min - 1e-9:  # regeneration beyond what the pack accepts
                p_bat = _limit_regen(p, shares, scr, p_min, mt)
        disc = bat.power_discriminant(p_bat, ocv, rr)
        if disc < 0.0:
            status[0] = k + 1
            status[1] = p_bat
            status[2] = bat.max_power_W(ocv, rr)
            return
        cur = bat.current_at_discriminant_A(p_bat, ocv, disc)
        charge = charge + cur * dt[k]
        soc_end = bat.coulomb_count_pct(soc0, charge, cap)
        if slot[S_BATTERY_CURRENT_EXCEEDED] >= 0:
            i_lo, i_hi = _limits_at(soc, ocv, rr, p, bt, has_bms_soc)
            out[slot[S_BATTERY_CURRENT_EXCEEDED], r, k] = 1.0 if (cur > i_hi + 1e-9 or cur < i_lo - 1e-9) else 0.0
        _put(out, slot, S_WHEEL_POWER_W, r, k, p_wheel)
        _put(out, slot, S_INERTIA_POWER_W, r, k, f_inertia * v)
        _put(out, slot, S_WHEEL_INERTIA_POWER_W, r, k, f_wheel_inertia * v)
        _put(out, slot, S_AERODYNAMIC_POWER_W, r, k, terms[0] * v)
        _put(out, slot, S_ROLLING_POWER_W, r, k, terms[1] * v)
        _put(out, slot, S_GRADE_POWER_W, r, k, terms[2] * v)
        _put(out, slot, S_LOSS_BATTERY_W, r, k, cur * cur * rr)
        _put(out, slot, S_BATTERY_INTERNAL_POWER_W, r, k, ocv * cur)
        _put(out, slot, S_BATTERY_POWER_W, r, k, p_bat)
        _put(out, slot, S_BATTERY_CURRENT_A, r, k, cur)
        _put(out, slot, S_BATTERY_VOLTAGE_V, r, k, bat.terminal_voltage_V(ocv, rr, cur))
        _put(out, slot, S_BATTERY_OCV_V, r, k, ocv)
        _put(out, slot, S_SOC_PCT, r, k, soc)
        _put(out, slot, S_SOC_END_PCT, r, k, soc_end)
        if forward:
            _forward(p, shares, scr, out, slot, r, k, v, moving, locked, p_wheel)
        soc = soc_end
    status[0] = 0


@numba.njit(parallel=True, cache=True)
def run_batch(P, shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, scr, status):
    """Every row of ``P`` over the cycle (rows in parallel); see :func:`run_row`."""
    for r in numba.prange(P.shape[0]):
        run_row(r, P[r], shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, scr[r], status[r])


# ---------------------------------------------------------------------------------------- driver
def _column(x):
    """A parameter: a float, or a batched (B, 1) / (B,) array as B floats."""
    if isinstance(x, (float, int, np.floating, np.integer)):
        return float(x)
    return np.asarray(x, dtype=float).reshape(-1)


def _parameters(vehicle, n: int, temperature_C, soc0_pct):
    """(P (n, len(PARAMS)), branch shares, battery tables, BMS-SOC flag, converter tables, motor
    tables, extras) for the kernel; every value from the component functions the numpy engine uses."""
    from rigenergy.components.driveline import (motor_side_inertia_kgm2, topology, wheel_equivalent_mass_kg)
    from rigenergy.components.motor import EfficiencyMap
    from rigenergy.components.power_electronics import auxiliary_battery_power_W
    from rigenergy.units import KMH

    b = vehicle.battery
    topo = topology(vehicle)
    br = topo.branches[0]
    if len(br.stages) > 2:
        raise ValueError(f"engine='compiled': at most 2 gear stages per branch, got {len(br.stages)}")
    emap = EfficiencyMap.from_motor(vehicle.motor)
    factor, r_soc, r_col = bat.resistance_column(b, temperature_C)
    fc_t, fd_t = bat.bms_current_factors(b, None, temperature_C)
    cols = dict(mass_kg=vehicle.mass_kg, rolling_resistance=vehicle.rolling_resistance,
                air_density_kgm3=vehicle.air_density_kgm3, frontal_area_m2=vehicle.frontal_area_m2,
                drag_coefficient=vehicle.drag_coefficient, gravity_mps2=vehicle.gravity_mps2,
                wheel_radius_m=vehicle.wheel_radius_m, wheel_equivalent_mass_kg=wheel_equivalent_mass_kg(vehicle),
                n_stages=len(br.stages), branch_ratio=br.ratio, has_tc=float(topo.has_torque_converter),
                j_motor_side_kgm2=motor_side_inertia_kgm2(vehicle),
                central=float(vehicle.driveline.configuration == "central"),
                t_max_Nm=emap.max_torque_Nm, p_max_W=emap.max_power_W, w_max_radps=emap.max_speed_radps,
                kc=emap.copper_W_per_Nm2, ki=emap.iron_W_per_radps, kw=emap.windage_W_per_radps3, c0=emap.constant_W,
                eta_inv=vehicle.inverter_efficiency,
                p_aux_bat_W=auxiliary_battery_power_W(vehicle.aux_power_W, vehicle.dcdc_efficiency),
                n_series=b.cells_in_series, n_parallel=b.cells_in_parallel, r_factor=factor,
                capacity_Ah=b.capacity_Ah, soc0_pct=soc0_pct, soc_regen_max_pct=vehicle.controller.regen_soc_max_pct,
                fc_temperature=fc_t, fd_temperature=fd_t, i_discharge_cell_A=b.cell.max_discharge_current_A,
                i_charge_cell_A=b.cell.max_charge_current_A, u_min_cell_V=b.cell.min_voltage_V,
                u_max_cell_V=b.cell.max_voltage_V)
    for i, (_, gear) in enumerate(br.stages):
        cols.update({f"s{i + 1}_ratio": gear.ratio, f"s{i + 1}_eta": gear.efficiency,
                     f"s{i + 1}_idle_a": gear.idle_loss_W_per_radps, f"s{i + 1}_idle_b": gear.idle_loss_W_per_radps2})
    dummy = np.array([0.0, 1.0])
    tc = (dummy, dummy, dummy, dummy, dummy)
    if topo.has_torque_converter:
        tcp = vehicle.driveline.torque_converter
        inv = tcm.inverse_table(tcp)
        tc = (inv.h, inv.phi, inv.phi_tab, inv.psi_tab, inv.xi_tab)
        cols.update(engage_mps=tcp.engage_speed_kmh * KMH, tc_rho_d5=tcm.rho_d5(tcp.fluid_density_kgm3, tcp.pump_diameter_m))
    if vehicle.driveline.configuration == "central":
        trans = vehicle.driveline.transmission
        cols.update(coulomb_Nm=trans.coulomb_friction_Nm, viscous_Nms=trans.viscous_friction_Nms)
    P = np.zeros((n, len(PARAMS)))
    for name, value in cols.items():
        P[:, _P[name]] = _column(value)
    has_bms_soc = b.bms_soc_pct is not None
    bms = (b.bms_soc_pct, b.bms_charge_soc_factor, b.bms_discharge_soc_factor) if has_bms_soc else (dummy,) * 3
    bt = tuple(np.ascontiguousarray(x, dtype=float) for x in (b.ocv_soc_pct, b.ocv_cell_V, r_soc, r_col) + bms)
    ts, tt, tz = emap.kernel_arrays()
    mt = (np.ascontiguousarray(ts, dtype=float), np.ascontiguousarray(tt, dtype=float),
          np.ascontiguousarray(tz, dtype=float), np.arange(len(ts)) * 1.0, np.arange(len(tt)) * 1.0,
          emap.table_loss_W is not None)
    shares = np.array([x.share for x in topo.branches], dtype=float)
    tc = tuple(np.ascontiguousarray(x, dtype=float) for x in tc)
    return P, shares, bt, has_bms_soc, tc, mt, dict(topo=topo, emap=emap, stage_names=[s for s, _ in br.stages])


def run(vehicle, cycle_arrays, cycle_name, n_batch, names, forward: bool, temperature_C, soc0_pct):
    """Run the kernel for ``n_batch`` rows (None: unbatched) over ``cycle_arrays`` (the intervals'
    mean speed, acceleration, grade and length); returns ({name: array} for the kernel's series
    among ``names`` -- stage losses under their stage names --, extras)."""
    from rigenergy.errors import BatteryLimitError

    n = 1 if n_batch is None else n_batch
    P, shares, bt, has_bms_soc, tc, mt, extra = _parameters(vehicle, n, temperature_C, soc0_pct)
    stage_key = {f"loss_{s}_W": f"loss_stage{i + 1}_W" for i, s in enumerate(extra["stage_names"])}
    wanted = [stage_key.get(k, k) for k in names]
    kernel_names = [k for k in wanted if k in _S]
    slot = np.full(len(SERIES), -1, dtype=np.int64)
    for j, k in enumerate(kernel_names):
        slot[_S[k]] = j
    v_c, a_c, g_c, dt = (np.ascontiguousarray(x, dtype=float) for x in cycle_arrays)
    out = np.empty((len(kernel_names), n, len(v_c)))
    scr = np.empty((n, len(shares), N_FIELDS))
    status = np.zeros((n, 3))
    if n == 1:
        run_row(0, P[0], shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, scr[0], status[0])
    else:
        run_batch(P, shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, scr, status)
    bad = np.flatnonzero(status[:, 0])
    if bad.size:
        k, p_W, p_max = status[bad[0]]
        raise BatteryLimitError(
            f"battery cannot deliver {p_W / 1e3:.1f} kW in cycle '{cycle_name}' (interval {int(k) - 1}): the "
            f"OCV-R limit OCV^2/(4R) is {p_max / 1e3:.1f} kW; use a larger pack or less power")
    series = {}
    for k, w in zip(names, wanted):
        if w in _S:
            a = out[kernel_names.index(w)]
            series[k] = a[0] if n_batch is None else a
    return series, extra
