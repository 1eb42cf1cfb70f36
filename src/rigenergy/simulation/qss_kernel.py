"""The compiled engine of the quasi-static model (:func:`rigenergy.simulation.qss.simulate_qss` with
``engine="compiled"``): one pass over the cycle per parameter set, in chunks of intervals.

The numpy engine solves the coupling between SOC and battery current (OCV and R depend on SOC)
by a fixed point of whole-cycle passes, stopped at ``soc_tol_pct``. Here the SOC at the start of
sample k is known when sample k is computed (coulomb counting of the currents before it), so one
pass gives the exact solution of the same equations: every sample is the numpy engine's final
pass evaluated at the converged SOC (the same branch, converter, envelope, regeneration and BMS
limits, the same bisection of the regen torque where the pack cannot take the power). The two
engines therefore agree to within the numpy engine's SOC tolerance (docs/model.md).

A batch runs its rows in parallel (:func:`run_batch`). A single run uses both cores when the
machine has two (:func:`run_row_shared`, with :func:`claim_chunks` on the helper thread of
:mod:`rigenergy.numerics.worker`): the SOC-independent work of the chunks is shared, the SOC
recursion stays on the caller's thread, and the series are bit for bit those of the serial
:func:`run_row` (``RIGENERGY_THREADS=1``).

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
from rigenergy.components.chassis import (aerodynamic_force_N, grade_force_N, road_load_terms_N, rolling_force_N,
                                          wheel_force_N)
from rigenergy.components.power_electronics import dc_power_W
from rigenergy.numerics import atomic, jit
from rigenergy.numerics.fma import fma
from rigenergy.numerics.interp import interp_segments
from rigenergy.simulation.dynamic_kernel import _bilinear
from rigenergy.simulation.qss_pack import PARAMS, SERIES
from rigenergy.units import S_PER_H

jit.register()  # the component functions below are compiled into the kernel (numerics.jit)

# the column numbers as module constants (numba reads them as compile-time constants)
(P_MASS_KG, P_ROLLING_RESISTANCE, P_AIR_DENSITY_KGM3, P_FRONTAL_AREA_M2, P_DRAG_COEFFICIENT, P_GRAVITY_MPS2,
 P_WHEEL_RADIUS_M, P_WHEEL_EQUIVALENT_MASS_KG, P_N_STAGES, P_S1_RATIO, P_S1_ETA, P_S1_IDLE_A, P_S1_IDLE_B,
 P_S2_RATIO, P_S2_ETA, P_S2_IDLE_A, P_S2_IDLE_B, P_BRANCH_RATIO, P_HAS_TC, P_ENGAGE_MPS, P_TC_RHO_D5,
 P_J_MOTOR_SIDE_KGM2, P_CENTRAL, P_COULOMB_NM, P_VISCOUS_NMS, P_T_MAX_NM, P_P_MAX_W, P_W_MAX_RADPS, P_KC, P_KI,
 P_KW, P_C0, P_ETA_INV, P_P_AUX_BAT_W, P_N_SERIES, P_N_PARALLEL, P_R_FACTOR, P_CAPACITY_AH, P_SOC0_PCT,
 P_SOC_REGEN_MAX_PCT, P_FC_TEMPERATURE, P_FD_TEMPERATURE, P_I_DISCHARGE_CELL_A, P_I_CHARGE_CELL_A, P_U_MIN_CELL_V,
 P_U_MAX_CELL_V) = range(len(PARAMS))

(S_WHEEL_POWER_W, S_BRAKE_POWER_W, S_INERTIA_POWER_W, S_WHEEL_INERTIA_POWER_W, S_AERODYNAMIC_POWER_W,
 S_ROLLING_POWER_W, S_GRADE_POWER_W, S_DRIVELINE_INERTIA_POWER_W, S_LOSS_MOTOR_W, S_LOSS_INVERTER_W,
 S_LOSS_TRANSMISSION_FRICTION_W, S_LOSS_TORQUE_CONVERTER_W, S_LOSS_STAGE1_W, S_LOSS_STAGE2_W, S_LOSS_BATTERY_W,
 S_BATTERY_INTERNAL_POWER_W, S_BATTERY_POWER_W, S_BATTERY_CURRENT_A, S_BATTERY_VOLTAGE_V, S_BATTERY_OCV_V,
 S_SOC_PCT, S_SOC_END_PCT, S_MOTOR_SPEED_RADPS, S_MOTOR_TORQUE_NM, S_MOTOR_ELECTRICAL_POWER_W, S_MOTOR_MECH_POWER_W,
 S_LOCKUP_ENGAGED, S_MOTOR_TORQUE_EXCEEDED, S_BATTERY_CURRENT_EXCEEDED) = range(len(SERIES))

# per-branch scratch fields (one sample)
F_P_T, F_W_M, F_T_INERTIA, F_T_FRIC, F_T_MOTOR, F_T_LIMIT, F_T_USED, F_P_E, F_W_IN1, F_W_IN2 = range(10)
N_FIELDS = 10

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
def _battery_at(soc, p, bt):
    """(OCV, R) of the pack at ``soc`` (:func:`battery.ocv_V`, :func:`battery.resistance_function`),
    each one fused multiply-add on ``soc`` from the tables' lines (:func:`interp_segments`: this
    is the SOC recursion's path)."""
    ocv = interp_segments(soc, bt[0], bt[1], bt[2], p[P_N_SERIES])
    rr = interp_segments(soc, bt[3], bt[4], bt[5], p[P_R_FACTOR])
    return ocv, rr


@numba.njit(cache=True, inline="always")
def _limits_at(soc, ocv, rr, p, bt, has_bms_soc):
    """(I_min, I_max) of :func:`battery.current_limits_A` with the BMS's derating at ``soc``."""
    fc = p[P_FC_TEMPERATURE]
    fd = p[P_FD_TEMPERATURE]
    if has_bms_soc:
        fc, fd = bat.bms_soc_factors(fc, fd, soc, bt[6], bt[7], bt[8])
    return bat.pack_current_limits_A(ocv, rr, fc, fd, p[P_N_SERIES], p[P_N_PARALLEL], p[P_I_DISCHARGE_CELL_A],
                                     p[P_I_CHARGE_CELL_A], p[P_U_MIN_CELL_V], p[P_U_MAX_CELL_V])


@numba.njit(cache=True, inline="always")
def _charge_limit_at(soc, ocv, rr, p, bt, has_bms_soc):
    """I_min of :func:`_limits_at` alone."""
    fc = p[P_FC_TEMPERATURE]
    if has_bms_soc:
        fc, _ = bat.bms_soc_factors(fc, 1.0, soc, bt[6], bt[7], bt[8])
    return bat.pack_charge_limit_A(ocv, rr, fc, p[P_N_SERIES], p[P_N_PARALLEL], p[P_I_CHARGE_CELL_A],
                                   p[P_U_MAX_CELL_V])


# The kernel works on the intervals in chunks of CHUNK (the scratch stays in the core's cache), in
# three passes per chunk over scratch arrays ``sa[field, branch, k - o]`` and ``cy[CY_*, k - o]``
# (``o``: the chunk's first interval): the SOC-independent work (road load, gear stages, converter,
# envelope, the motor torque with regeneration allowed and its electrical and DC power) in short
# loops over the intervals that the compiler vectorises; the SOC recursion alone, serial, which
# corrects the torques of the intervals where a SOC rule applies (regeneration cut above
# ``soc_regen_max_pct``, the pack's charge limit); the forward accounting, vectorised again.
# Every value is the same floating-point operation in the same order as in the per-interval loop
# it replaced (the series are bit for bit those of that loop).
CY_P_WHEEL, CY_P_BAT, CY_PW, CY_SINK = range(4)
CHUNK = 2048  # intervals per chunk of a batch row (its scratch stays in cache)


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def _road(p, v_c, a_c, g_c, k0, k1, o, cy, out, slot, r):
    """Wheel power into ``cy[CY_P_WHEEL]`` and the road-load series (wheel, inertia, aero, ...).
    (Every loop here runs over views of the chunk from index 0: the compiler vectorises it.)"""
    m, mw, cr = p[P_MASS_KG], p[P_WHEEL_EQUIVALENT_MASS_KG], p[P_ROLLING_RESISTANCE]
    rho, area, cd, g = p[P_AIR_DENSITY_KGM3], p[P_FRONTAL_AREA_M2], p[P_DRAG_COEFFICIENT], p[P_GRAVITY_MPS2]
    n, vv, aa, gg, pwh = k1 - k0, v_c[k0:k1], a_c[k0:k1], g_c[k0:k1], cy[CY_P_WHEEL, k0 - o:k1 - o]
    for i in range(n):
        pwh[i] = wheel_force_N(m * aa[i] + mw * aa[i], road_load_terms_N(vv[i], gg[i], m, cr, rho, area, cd, g)) * vv[i]
    if slot[S_WHEEL_POWER_W] >= 0:
        dst = out[slot[S_WHEEL_POWER_W], r, k0:k1]
        for i in range(n):
            dst[i] = pwh[i]
    if slot[S_INERTIA_POWER_W] >= 0:
        dst = out[slot[S_INERTIA_POWER_W], r, k0:k1]
        for i in range(n):
            dst[i] = m * aa[i] * vv[i]
    if slot[S_WHEEL_INERTIA_POWER_W] >= 0:
        dst = out[slot[S_WHEEL_INERTIA_POWER_W], r, k0:k1]
        for i in range(n):
            dst[i] = mw * aa[i] * vv[i]
    if slot[S_AERODYNAMIC_POWER_W] >= 0:
        dst = out[slot[S_AERODYNAMIC_POWER_W], r, k0:k1]
        for i in range(n):
            dst[i] = aerodynamic_force_N(vv[i], rho, area, cd) * vv[i]
    if slot[S_ROLLING_POWER_W] >= 0:
        dst = out[slot[S_ROLLING_POWER_W], r, k0:k1]
        for i in range(n):
            dst[i] = rolling_force_N(vv[i], gg[i], m, cr, g) * vv[i]
    if slot[S_GRADE_POWER_W] >= 0:
        dst = out[slot[S_GRADE_POWER_W], r, k0:k1]
        for i in range(n):
            dst[i] = grade_force_N(gg[i], m, g) * vv[i]


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def _backward(p, share, ib, v_c, a_c, k0, k1, o, sa, cy, tc, mt):
    """One branch backward from its share of the wheel power to the motor shaft
    (:func:`rigenergy.simulation.qss._backward_branch`), then its motor torque within the lower
    limit with regeneration allowed (no regeneration through an open converter) and its DC power,
    added to ``cy[CY_P_BAT]``. Short loops (few arrays written each), so that they vectorise."""
    rw = p[P_WHEEL_RADIUS_M]
    n, j0, j1, vv, aa = k1 - k0, k0 - o, k1 - o, v_c[k0:k1], a_c[k0:k1]
    pt, wm, ts, pwh = sa[F_P_T, ib, j0:j1], sa[F_W_M, ib, j0:j1], sa[F_T_MOTOR, ib, j0:j1], cy[CY_P_WHEEL, j0:j1]
    for i in range(n):
        pt[i] = share * pwh[i]
        wm[i] = vv[i] / rw
    for st in range(int(p[P_N_STAGES]) - 1, -1, -1):  # wheel side first
        c = P_S1_RATIO + 4 * st
        ratio, eta, ia, ib2 = p[c], p[c + 1], p[c + 2], p[c + 3]
        wi = sa[F_W_IN1 + st, ib, j0:j1]
        for i in range(n):
            w_in = gears.input_speed_radps(wm[i], ratio)
            wi[i] = w_in
            pt[i] = gears.input_power_W(pt[i], w_in, eta, ia, ib2) if vv[i] > 0.0 else 0.0
        for i in range(n):
            wm[i] = wi[i]
    for i in range(n):
        ts[i] = pt[i] / wm[i] if wm[i] > 0 else 0.0
    has_tc = p[P_HAS_TC] != 0.0
    eng = p[P_ENGAGE_MPS]
    if has_tc:
        for i in range(n):
            if vv[i] > 0.0 and not vv[i] >= eng:  # moving, converter open
                wm[i], ts[i], _ = tcm.pump_point(ts[i], wm[i], p[P_TC_RHO_D5], tc[0], tc[1], tc[2], tc[3], tc[4])
    jm, br, central = p[P_J_MOTOR_SIDE_KGM2], p[P_BRANCH_RATIO], p[P_CENTRAL] != 0.0
    cc, cv = p[P_COULOMB_NM], p[P_VISCOUS_NMS]
    tin, tf, tl, tu = sa[F_T_INERTIA, ib, j0:j1], sa[F_T_FRIC, ib, j0:j1], sa[F_T_LIMIT, ib, j0:j1], \
        sa[F_T_USED, ib, j0:j1]
    for i in range(n):
        tin[i] = jm * (br * aa[i] / rw) * (1.0 if vv[i] > 0.0 else 0.0)
    for i in range(n):
        tf[i] = cc + cv * wm[i] if central and wm[i] > 0 else 0.0
    t_max, p_max, w_max = p[P_T_MAX_NM], p[P_P_MAX_W], p[P_W_MAX_RADPS]
    for i in range(n):
        ts[i] = ts[i] + tin[i] + tf[i]
    for i in range(n):
        tl[i] = _envelope(wm[i], t_max, p_max, w_max)
    for i in range(n):
        lo = -tl[i]
        if has_tc and not vv[i] >= eng:
            lo = max(tin[i] + tf[i], lo)
        tu[i] = max(ts[i], lo)
    _powers(p, n, tu, wm, sa[F_P_E, ib, j0:j1], cy[CY_P_BAT, j0:j1], mt)


@numba.njit(cache=True, inline="always")
def _powers(p, n, tu, wm, pe, pb, mt):
    """A branch's electrical power ``pe`` at its torques ``tu``, its DC power added to ``pb``."""
    eta_inv = p[P_ETA_INV]
    if mt[5]:
        for i in range(n):
            pe[i] = _electrical_W(tu[i], wm[i], p, mt)
    else:
        kc, ki, kw, c0 = p[P_KC], p[P_KI], p[P_KW], p[P_C0]
        for i in range(n):
            pe[i] = tu[i] * wm[i] + _analytic_loss(tu[i], wm[i], kc, ki, kw, c0)
    for i in range(n):
        pb[i] = pb[i] + dc_power_W(pe[i], eta_inv)


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def _independent(p, shares, v_c, a_c, g_c, k0, k1, o, tc, mt, sa, cy, out, slot, r):
    """The SOC-independent pass over intervals k0..k1-1."""
    _road(p, v_c, a_c, g_c, k0, k1, o, cy, out, slot, r)
    pb = cy[CY_P_BAT, k0 - o:k1 - o]
    for i in range(k1 - k0):
        pb[i] = p[P_P_AUX_BAT_W]
    for ib in range(shares.shape[0]):
        _backward(p, shares[ib], ib, v_c, a_c, k0, k1, o, sa, cy, tc, mt)


@numba.njit(cache=True, inline="always")
def _set_torque(p, ib, sa, j, t_m, mt):
    """Branch ``ib`` of interval ``j`` at motor torque ``t_m``: its powers; returns the DC power."""
    sa[F_T_USED, ib, j] = t_m
    sa[F_P_E, ib, j] = _electrical_W(t_m, sa[F_W_M, ib, j], p, mt)
    return dc_power_W(sa[F_P_E, ib, j], p[P_ETA_INV])


@numba.njit(cache=True, inline="always")
def _no_regen(p, nb, sa, j, mt):
    """Interval ``j`` without regeneration (SOC at or above ``soc_regen_max_pct``): every branch's
    torque at least its coasting torque; returns the battery power."""
    p_bat = p[P_P_AUX_BAT_W]
    for ib in range(nb):
        lo = max(sa[F_T_INERTIA, ib, j] + sa[F_T_FRIC, ib, j], -sa[F_T_LIMIT, ib, j])
        p_bat = p_bat + _set_torque(p, ib, sa, j, max(sa[F_T_MOTOR, ib, j], lo), mt)
    return p_bat


@numba.njit(cache=True, inline="always")
def _limit_regen(p, nb, sa, j, p_min, mt):
    """:func:`rigenergy.simulation.qss._limit_regen` for one interval: raise the regen torque so
    that the battery takes ``p_min``, an equal DC share per branch; returns the battery power."""
    target = (p_min - p[P_P_AUX_BAT_W]) / nb
    p_bat = p[P_P_AUX_BAT_W]
    for ib in range(nb):
        t_used = sa[F_T_USED, ib, j]
        t_new = _bisect_torque(t_used, 0.0, sa[F_W_M, ib, j], target, p, mt)
        p_bat = p_bat + _set_torque(p, ib, sa, j, max(t_new, t_used), mt)
    return p_bat


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def _soc_pass(p, nb, v_c, dt, k0, k1, o, bt, has_bms_soc, mt, sa, cy, out, slot, r, status):
    """The SOC recursion over intervals k0..k1-1 from ``status[3]`` (SOC) and ``status[4]``
    (charge); returns False at the first interval the pack cannot deliver (``status[:3]``:
    interval + 1, battery power, its limit)."""
    soc0, cap, soc = p[P_SOC0_PCT], p[P_CAPACITY_AH], status[3]
    charge = status[4]
    per_As = -100.0 / (S_PER_H * cap)  # the SOC at the intervals' starts as bat.soc_at_starts_pct forms it
    for k in range(k0, k1):
        j = k - o
        moving = v_c[k] > 0.0
        # the battery at the SOC of the interval's start (`soc`: coulomb count of the currents before it)
        ocv, rr = _battery_at(soc, p, bt)
        p_bat = cy[CY_P_BAT, j]
        if not (soc < p[P_SOC_REGEN_MAX_PCT] or not moving):
            p_bat = _no_regen(p, nb, sa, j, mt)
            status[5] += 1.0
        if p_bat < 0.0:
            i_min = _charge_limit_at(soc, ocv, rr, p, bt, has_bms_soc)
            p_min = bat.power_at_current_W(ocv, rr, i_min)
            if p_bat < p_min - 1e-9:  # regeneration beyond what the pack accepts
                p_bat = _limit_regen(p, nb, sa, j, p_min, mt)
                status[5] += 1.0
        disc = bat.power_discriminant(p_bat, ocv, rr)
        if disc < 0.0:
            status[0] = k + 1
            status[1] = p_bat
            status[2] = bat.max_power_W(ocv, rr)
            return False
        cur = bat.current_at_discriminant_A(p_bat, ocv, disc)
        charge = fma(cur, dt[k], charge)
        soc_end = bat.coulomb_count_pct(soc0, charge, cap)
        if slot[S_BATTERY_CURRENT_EXCEEDED] >= 0:
            i_lo, i_hi = _limits_at(soc, ocv, rr, p, bt, has_bms_soc)
            out[slot[S_BATTERY_CURRENT_EXCEEDED], r, k] = 1.0 if (cur > i_hi + 1e-9 or cur < i_lo - 1e-9) else 0.0
        _put(out, slot, S_LOSS_BATTERY_W, r, k, cur * cur * rr)
        _put(out, slot, S_BATTERY_INTERNAL_POWER_W, r, k, ocv * cur)
        _put(out, slot, S_BATTERY_POWER_W, r, k, p_bat)
        _put(out, slot, S_BATTERY_CURRENT_A, r, k, cur)
        _put(out, slot, S_BATTERY_VOLTAGE_V, r, k, bat.terminal_voltage_V(ocv, rr, cur))
        _put(out, slot, S_BATTERY_OCV_V, r, k, ocv)
        _put(out, slot, S_SOC_PCT, r, k, soc)
        _put(out, slot, S_SOC_END_PCT, r, k, soc_end)
        soc = fma(charge, per_As, soc0)  # (one fused multiply-add: shorter than soc_end's division on the path)
    status[3] = soc
    status[4] = charge
    return True


@numba.njit(cache=True, inline="always")
def _dst(out, slot, s, r, k0, k1, cy, j0, j1):
    """Series ``s`` of intervals k0..k1-1 zeroed, or a scratch row if it is not kept."""
    d = out[slot[s], r, k0:k1] if slot[s] >= 0 else cy[CY_SINK, j0:j1]
    for i in range(k1 - k0):
        d[i] = 0.0
    return d


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def _forward(p, shares, v_c, k0, k1, o, sa, cy, out, slot, r):
    """Brakes and per-component losses forward from the torques used
    (:func:`rigenergy.simulation.qss._forward_accounting`), intervals k0..k1-1, summed over the
    branches in their order; one short loop per series (vectorised)."""
    has_tc, eng, eta_inv = p[P_HAS_TC] != 0.0, p[P_ENGAGE_MPS], p[P_ETA_INV]
    n, j0, j1, vv = k1 - k0, k0 - o, k1 - o, v_c[k0:k1]
    brake, dl = _dst(out, slot, S_BRAKE_POWER_W, r, k0, k1, cy, j0, j1), \
        _dst(out, slot, S_DRIVELINE_INERTIA_POWER_W, r, k0, k1, cy, j0, j1)
    lm, li = _dst(out, slot, S_LOSS_MOTOR_W, r, k0, k1, cy, j0, j1), \
        _dst(out, slot, S_LOSS_INVERTER_W, r, k0, k1, cy, j0, j1)
    lf, ltc = _dst(out, slot, S_LOSS_TRANSMISSION_FRICTION_W, r, k0, k1, cy, j0, j1), \
        _dst(out, slot, S_LOSS_TORQUE_CONVERTER_W, r, k0, k1, cy, j0, j1)
    l1, l2 = _dst(out, slot, S_LOSS_STAGE1_W, r, k0, k1, cy, j0, j1), \
        _dst(out, slot, S_LOSS_STAGE2_W, r, k0, k1, cy, j0, j1)
    pel, pme = _dst(out, slot, S_MOTOR_ELECTRICAL_POWER_W, r, k0, k1, cy, j0, j1), \
        _dst(out, slot, S_MOTOR_MECH_POWER_W, r, k0, k1, cy, j0, j1)
    exc, lock = _dst(out, slot, S_MOTOR_TORQUE_EXCEEDED, r, k0, k1, cy, j0, j1), \
        _dst(out, slot, S_LOCKUP_ENGAGED, r, k0, k1, cy, j0, j1)
    pw, pwh = cy[CY_PW, j0:j1], cy[CY_P_WHEEL, j0:j1]
    for ib in range(shares.shape[0]):
        tu, wm, tin, tf = sa[F_T_USED, ib, j0:j1], sa[F_W_M, ib, j0:j1], sa[F_T_INERTIA, ib, j0:j1], \
            sa[F_T_FRIC, ib, j0:j1]
        pe, pt, tm, tl = sa[F_P_E, ib, j0:j1], sa[F_P_T, ib, j0:j1], sa[F_T_MOTOR, ib, j0:j1], sa[F_T_LIMIT, ib, j0:j1]
        for i in range(n):
            lm[i] = lm[i] + pe[i] - tu[i] * wm[i]
        for i in range(n):
            li[i] = li[i] + dc_power_W(pe[i], eta_inv) - pe[i]
        for i in range(n):
            lf[i] = lf[i] + tf[i] * wm[i]
        for i in range(n):
            dl[i] = dl[i] + tin[i] * wm[i]
        if has_tc:
            for i in range(n):
                p_pump = (tu[i] - tin[i] - tf[i]) * wm[i]
                p_t = p_pump if vv[i] >= eng else max(pt[i], 0.0)
                ltc[i] = ltc[i] + p_pump - p_t
                pw[i] = p_t
        else:
            for i in range(n):
                pw[i] = (tu[i] - tin[i] - tf[i]) * wm[i]
        for st in range(int(p[P_N_STAGES])):  # motor side first
            c = P_S1_RATIO + 4 * st
            eta, ia, ib2 = p[c + 1], p[c + 2], p[c + 3]
            ls, wi = l1 if st == 0 else l2, sa[F_W_IN1 + st, ib, j0:j1]
            for i in range(n):
                p_out = gears.output_power_W(pw[i], wi[i], eta, ia, ib2) if vv[i] > 0.0 else 0.0
                ls[i] = ls[i] + pw[i] - p_out
                pw[i] = p_out
        share = shares[ib]
        for i in range(n):
            if tu[i] > tm[i] + 1e-12 or (has_tc and not vv[i] >= eng and pt[i] < 0.0):  # braking
                brake[i] = brake[i] + (share * pwh[i] - pw[i])
        for i in range(n):
            pel[i] = pel[i] + pe[i]
        for i in range(n):
            pme[i] = pme[i] + tu[i] * wm[i]
        for i in range(n):
            exc[i] = 1.0 if exc[i] != 0.0 or tm[i] > tl[i] + 1e-9 else 0.0
    for i in range(n):
        lock[i] = 1.0 if (not has_tc or vv[i] >= eng) else 0.0
    for s, f in ((S_MOTOR_SPEED_RADPS, F_W_M), (S_MOTOR_TORQUE_NM, F_T_USED)):
        if slot[s] >= 0:
            dst, src = out[slot[s], r, k0:k1], sa[f, 0, j0:j1]
            for i in range(n):
                dst[i] = src[i]


@numba.njit(cache=True, inline="always")
def _start(p, status):  # the SOC recursion's start: the initial SOC (status[3]), no charge drawn (status[4])
    status[3] = bat.coulomb_count_pct(p[P_SOC0_PCT], 0.0, p[P_CAPACITY_AH])
    status[4] = 0.0


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def run_row(r, p, shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, sa, cy, status):
    """Parameter set ``p`` (row ``r`` of the outputs) over the cycle, in chunks of the scratch's
    length, the three passes per chunk; ``status[:3]``: see :func:`_soc_pass`, zeros if the pack
    delivers."""
    n, size = v_c.shape[0], sa.shape[2]
    _start(p, status)
    for k0 in range(0, n, size):
        k1 = min(n, k0 + size)
        _independent(p, shares, v_c, a_c, g_c, k0, k1, k0, tc, mt, sa, cy, out, slot, r)
        if not _soc_pass(p, shares.shape[0], v_c, dt, k0, k1, k0, bt, has_bms_soc, mt, sa, cy, out, slot, r, status):
            return
        if forward:
            _forward(p, shares, v_c, k0, k1, k0, sa, cy, out, slot, r)
    status[0] = 0


@numba.njit(parallel=True, cache=True)
def run_batch(P, shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, status, chunk):
    """Every row of ``P`` over the cycle (rows in parallel, scratch per row); see :func:`run_row`."""
    size = min(chunk, v_c.shape[0])
    for r in numba.prange(P.shape[0]):
        sa = np.empty((N_FIELDS, shares.shape[0], size))
        cy = np.empty((4, size))
        run_row(r, P[r], shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, sa, cy, status[r])


# A single run on two cores (:func:`run_row_shared` on the caller's thread, :func:`claim_chunks` on
# the helper thread of :mod:`rigenergy.numerics.worker`). Both claim chunks (counter ``ctl[0]``,
# compare-exchange) and write their SOC-independent pass and, speculatively, forward accounting
# (torques with regeneration allowed), then set the chunk's flag ``ctl[CTL_DONE + c]`` (release).
# The caller takes the chunks in order: it claims work itself while the next is not ready, runs
# the SOC recursion, redoes the forward accounting only if a SOC rule changed a torque in the
# chunk (``status[5]`` counts them) and publishes its progress (``ctl[CTL_USED]``). The scratch is
# a ring of RING chunk slots (chunk c in slot c % RING); a chunk is claimed only once its slot is
# free (chunk c - RING finished), so no claimer waits with a claim in hand and the caller waits
# only for a chunk the helper is computing; a helper that finds the ring full for SPIN_LIMIT
# checks leaves the rest to the caller. Same functions, same order as :func:`run_row` whichever
# thread computes a value: the series are the serial ones bit for bit.
CTL_USED, CTL_DONE = 8, 16  # cache lines of their own: the claims, the caller's progress, the flags
RING = 8  # chunk slots of the scratch (1.8 MB with one branch): 4 made the helper wait, more gave nothing
SPIN_LIMIT = 20_000  # checks of a full ring (about 0.1 ms: the caller frees a slot every 40 us) before leaving


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def _try_claim(ctl, n_chunks):  # the next chunk, claimed, if there is one and its slot is free now; else -1
    x = atomic.load_acquire(ctl, 0)
    if x < n_chunks and x < atomic.load_acquire(ctl, CTL_USED) + RING and atomic.compare_exchange(ctl, 0, x, x + 1):
        return x
    return -1


@numba.njit(cache=True, _nrt=False, error_model="numpy")
def _fill(p, shares, v_c, a_c, g_c, tc, mt, sa, cy, out, slot, forward, ctl, size, r, c):
    """Chunk ``c`` of a shared run (claimed, its slot free): its SOC-independent pass (and forward
    accounting) into slot c % RING, then its flag."""
    k0, k1 = c * size, min(v_c.shape[0], c * size + size)
    o = k0 - (c % RING) * size
    _independent(p, shares, v_c, a_c, g_c, k0, k1, o, tc, mt, sa, cy, out, slot, r)
    if forward:
        _forward(p, shares, v_c, k0, k1, o, sa, cy, out, slot, r)
    atomic.store_release(ctl, CTL_DONE + c, 1)


@numba.njit(cache=True, nogil=True, _nrt=False, error_model="numpy")
def claim_chunks(p, shares, v_c, a_c, g_c, tc, mt, sa, cy, out, slot, forward, ctl, size, r, health):
    """The helper thread's part of a shared run: claim and fill chunks until none is left, or the
    ring stays full for SPIN_LIMIT checks (then ``health[0]`` += 1); returns how many it filled."""
    n_chunks = (v_c.shape[0] + size - 1) // size
    done = 0
    spins = 0
    while atomic.load_acquire(ctl, 0) < n_chunks:
        c = _try_claim(ctl, n_chunks)
        if c >= 0:
            _fill(p, shares, v_c, a_c, g_c, tc, mt, sa, cy, out, slot, forward, ctl, size, r, c)
            done += 1
            spins = 0
        elif spins == SPIN_LIMIT:
            health[0] += 1
            break
        else:
            spins += 1
    return done


@numba.njit(cache=True, nogil=True, _nrt=False, error_model="numpy")
def run_row_shared(p, shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, sa, cy, status, ctl,
                   size, r):
    """:func:`run_row` for one parameter set (row ``r`` = 0, passed as an int64: a literal would
    compile the passes again), its chunks shared with whoever runs :func:`claim_chunks` on the same
    ``ctl`` (possibly nobody); scratch ``sa``, ``cy`` of RING chunks (or of every chunk, if fewer)."""
    n = v_c.shape[0]
    n_chunks = (n + size - 1) // size
    _start(p, status)
    for c in range(n_chunks):
        while atomic.load_acquire(ctl, CTL_DONE + c) == 0:
            x = _try_claim(ctl, n_chunks)
            if x >= 0:
                _fill(p, shares, v_c, a_c, g_c, tc, mt, sa, cy, out, slot, forward, ctl, size, r, x)
            else:
                status[6] += 1.0  # a check spent waiting for the helper's chunk
        k0, k1 = c * size, min(n, c * size + size)
        o = k0 - (c % RING) * size
        corrected = status[5]
        if not _soc_pass(p, shares.shape[0], v_c, dt, k0, k1, o, bt, has_bms_soc, mt, sa, cy, out, slot, r, status):
            return
        if forward and status[5] != corrected:
            _forward(p, shares, v_c, k0, k1, o, sa, cy, out, slot, r)
        atomic.store_release(ctl, CTL_USED, c + 1)
    status[0] = 0


@numba.njit(cache=True, _nrt=False)
def close_shared(ctl):  # end a shared run, however the caller left it: nothing to claim or wait for
    atomic.fetch_add(ctl, 0, ctl.shape[0])
    atomic.store_release(ctl, CTL_USED, ctl.shape[0])
