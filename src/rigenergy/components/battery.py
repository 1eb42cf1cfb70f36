"""Battery pack from cells: OCV-R model (2.5)-(2.10).

Pack = cells_in_series x cells_in_parallel identical cells:
OCV_pack = n_s * OCV_cell(SOC), R_pack = (n_s / n_p) * R_cell(SOC, T), Q_pack = n_p * Q_cell.
Terminal voltage U = OCV - R I (2.7) with I > 0 discharging. For a demanded terminal power P,
(2.5)-(2.7) give R I^2 - OCV I + P = 0, solved exactly by the root that tends to P/OCV:

    I = 2 P / (OCV + sqrt(OCV^2 - 4 R P))

which exists only while P <= OCV^2 / (4 R); beyond that :class:`BatteryLimitError`.
SOC by coulomb counting (2.8, 2.10) with coulombic efficiency 1:
SOC_k+1 = SOC_k - 100 * I_k dt / (3600 Q_Ah).

Resistance beyond the table (the rig's hidden effects ``resistance_low_soc`` and
``resistance_temperature``, :mod:`rigenergy.parameters.effects`): R0 is multiplied by
:func:`low_soc_resistance_factor` and :func:`temperature_resistance_factor`. Both are compiled
where the dynamic kernel calls them (``numerics.jit.jitable``, registered with numba when a kernel module is imported) and take numpy arrays elsewhere.
"""

from __future__ import annotations

import numpy as np
from rigenergy.numerics.jit import jitable

from rigenergy.errors import BatteryLimitError
from rigenergy.numerics.fma import fma
from rigenergy.numerics.interp import bilinear, interp
from rigenergy.units import S_PER_H


def ocv_V(battery, soc_pct):
    """Pack open-circuit voltage at SOC (%), from the cell table."""
    return battery.cells_in_series * np.interp(soc_pct, battery.ocv_soc_pct, battery.ocv_cell_V)


def cell_resistance_ohm(battery, soc_pct, temperature_C):
    """Cell internal resistance R(SOC, T) from the table (clamped at its edges)."""
    if np.ndim(temperature_C) == 0:  # one temperature: collapse the table once, then 1-D
        rows = battery.r_cell_mOhm
        t = np.clip(float(temperature_C), battery.r_temperature_C[0], battery.r_temperature_C[-1])
        col = np.array([np.interp(t, battery.r_temperature_C, rows[:, j]) for j in range(rows.shape[1])])
        return 1e-3 * np.interp(soc_pct, battery.r_soc_pct, col)
    return 1e-3 * bilinear(battery.r_temperature_C, battery.r_soc_pct, battery.r_cell_mOhm,
                           temperature_C, soc_pct)


def resistance_ohm(battery, soc_pct, temperature_C):
    """Pack resistance (n_s / n_p) R_cell(SOC, T), times ``battery.resistance_scale``."""
    return (battery.cells_in_series / battery.cells_in_parallel * battery.resistance_scale
            * cell_resistance_ohm(battery, soc_pct, temperature_C))


def resistance_column(battery, temperature_C):
    """(factor, SOC knots, cell column) with R_pack(soc) = factor * interp(soc, knots, column) at one
    temperature: the table collapsed once (what :func:`resistance_function` evaluates, and the
    compiled backward kernel's tables)."""
    factor = battery.cells_in_series / battery.cells_in_parallel * battery.resistance_scale * 1e-3
    rows = battery.r_cell_mOhm
    t = np.clip(float(temperature_C), battery.r_temperature_C[0], battery.r_temperature_C[-1])
    col = np.array([np.interp(t, battery.r_temperature_C, rows[:, j]) for j in range(rows.shape[1])])
    return factor, battery.r_soc_pct, col


def resistance_function(battery, temperature_C):
    """``soc -> R_pack`` for a fixed temperature (scalar or series); the table is collapsed once."""
    if np.ndim(temperature_C) == 0:
        factor, soc_knots, col = resistance_column(battery, temperature_C)
        return lambda soc: factor * np.interp(soc, soc_knots, col)
    factor = battery.cells_in_series / battery.cells_in_parallel * battery.resistance_scale * 1e-3
    return lambda soc: factor * bilinear(battery.r_temperature_C, battery.r_soc_pct, battery.r_cell_mOhm,
                                         temperature_C, soc)


@jitable
def low_soc_resistance_factor(soc_pct, gain, knee_pct):
    """1 + gain ((knee - SOC) / knee)^2 below the knee SOC, 1 at and above it (``knee_pct`` > 0)."""
    x = np.maximum(knee_pct - soc_pct, 0.0) / knee_pct
    return 1.0 + gain * x * x


@jitable
def temperature_resistance_factor(temperature_C, coeff_per_K, reference_C):
    """1 + coeff (reference - T) below the reference temperature, 1 at and above it."""
    return 1.0 + coeff_per_K * np.maximum(reference_C - temperature_C, 0.0)


@jitable
def max_power_W(ocv, r_ohm):
    """Largest terminal power the OCV-R model can deliver: OCV^2 / (4 R)."""
    return ocv * ocv / (4.0 * r_ohm)


def current_from_power_A(p_W, ocv, r_ohm, where: str = ""):
    """Exact solution of (2.5)-(2.7) for the current; raises beyond the battery's power limit."""
    disc = power_discriminant(p_W, ocv, r_ohm)
    if np.any(disc < 0.0):
        bad = np.flatnonzero(np.ravel(disc < 0.0))
        p = np.ravel(np.broadcast_to(p_W, np.shape(disc)))[bad[0]]
        pmax = np.ravel(np.broadcast_to(max_power_W(ocv, r_ohm), np.shape(disc)))[bad[0]]
        raise BatteryLimitError(
            f"battery cannot deliver {p / 1e3:.1f} kW{where}: the OCV-R limit OCV^2/(4R) is "
            f"{pmax / 1e3:.1f} kW ({bad.size} samples beyond it); use a larger pack or less power")
    return current_at_discriminant_A(p_W, ocv, disc)


@jitable
def power_discriminant(p_W, ocv, r_ohm):
    """OCV^2 - 4 R P: the discriminant of R I^2 - OCV I + P = 0 (negative beyond the power limit);
    one fused multiply-add in the compiled kernels (on the SOC recursion's path), the same
    expression in numpy (``a + (-b)`` is ``a - b`` exactly)."""
    return fma(ocv, ocv, r_ohm * (-4.0 * p_W))  # (R after the power: R is on the recursion's path)


@jitable
def current_at_discriminant_A(p_W, ocv, disc):
    """The root I = 2 P / (OCV + sqrt(disc)) of :func:`current_from_power_A` (``disc`` >= 0)."""
    return 2.0 * p_W / (ocv + np.sqrt(disc))


@jitable
def terminal_voltage_V(ocv, r_ohm, current_A):
    """U = OCV - R I (2.7)."""
    return ocv - r_ohm * current_A


def soc_after_pct(soc0_pct, current_A, dt_s, capacity_Ah):
    """SOC at the end of every interval by coulomb counting (cumulative sum on the last axis)."""
    return coulomb_count_pct(soc0_pct, np.cumsum(current_A * dt_s, axis=-1), capacity_Ah)


@jitable
def coulomb_count_pct(soc0_pct, charge_As, capacity_Ah):
    """SOC after the charge ``charge_As`` (A s, positive discharging) has left the pack (2.8, 2.10)."""
    return soc0_pct - 100.0 * charge_As / (S_PER_H * capacity_Ah)


def soc_at_starts_pct(soc0_pct, current_A, dt_s, capacity_Ah):
    """SOC at the start of every interval (the value the OCV and R are evaluated at)."""
    charge = current_A * dt_s
    out = np.empty(np.shape(charge))
    out[..., 0] = 0.0
    np.cumsum(charge[..., :-1], axis=-1, out=out[..., 1:])
    out *= -100.0 / (S_PER_H * capacity_Ah)
    out += soc0_pct
    return out


def bms_current_factors(battery, soc_pct=None, temperature_C=None):
    """(charge factor, discharge factor) of the BMS's current limits (``battery.bms_limits``, the
    vehicle schema): the temperature table times the SOC table, each interpolated and held at its
    ends; 1 without a table or without the state (None)."""
    fc, fd = 1.0, 1.0
    if battery.bms_temperature_C is not None and temperature_C is not None:
        fc = np.interp(temperature_C, battery.bms_temperature_C, battery.bms_charge_factor)
        fd = np.interp(temperature_C, battery.bms_temperature_C, battery.bms_discharge_factor)
    if battery.bms_soc_pct is not None and soc_pct is not None:
        fc, fd = bms_soc_factors(fc, fd, soc_pct, battery.bms_soc_pct, battery.bms_charge_soc_factor,
                                 battery.bms_discharge_soc_factor)
    return fc, fd


@jitable
def bms_soc_factors(fc, fd, soc_pct, soc_tab, charge_tab, discharge_tab):
    """The (charge, discharge) factors ``fc``, ``fd`` times the BMS's SOC tables at ``soc_pct``."""
    return fc * interp(soc_pct, soc_tab, charge_tab), fd * interp(soc_pct, soc_tab, discharge_tab)


def current_limits_A(battery, ocv, r_ohm, soc_pct=None, temperature_C=None):
    """(I_min <= 0, I_max >= 0) from cell current limits and cell voltage limits; with the pack's
    ``soc_pct`` and ``temperature_C`` also the BMS's derating (:func:`bms_current_factors`)."""
    fc, fd = bms_current_factors(battery, soc_pct, temperature_C)
    c = battery.cell
    return pack_current_limits_A(ocv, r_ohm, fc, fd, battery.cells_in_series, battery.cells_in_parallel,
                                 c.max_discharge_current_A, c.max_charge_current_A, c.min_voltage_V, c.max_voltage_V)


def charge_limit_A(battery, ocv, r_ohm, soc_pct=None, temperature_C=None):
    """I_min <= 0 of :func:`current_limits_A` alone (where only regeneration is checked)."""
    fc, _ = bms_current_factors(battery, soc_pct, temperature_C)
    c = battery.cell
    return pack_charge_limit_A(ocv, r_ohm, fc, battery.cells_in_series, battery.cells_in_parallel,
                               c.max_charge_current_A, c.max_voltage_V)


def discharge_limit_A(battery, ocv, r_ohm, soc_pct=None, temperature_C=None):
    """I_max >= 0 of :func:`current_limits_A` alone."""
    _, fd = bms_current_factors(battery, soc_pct, temperature_C)
    c = battery.cell
    return pack_discharge_limit_A(ocv, r_ohm, fd, battery.cells_in_series, battery.cells_in_parallel,
                                  c.max_discharge_current_A, c.min_voltage_V)


@jitable
def pack_current_limits_A(ocv, r_ohm, fc, fd, n_s, n_p, i_discharge_cell_A, i_charge_cell_A, u_min_cell_V,
                          u_max_cell_V):
    """(I_min <= 0, I_max >= 0) of :func:`current_limits_A` from the pack's numbers and the BMS
    factors ``fc`` (charge), ``fd`` (discharge)."""
    return (pack_charge_limit_A(ocv, r_ohm, fc, n_s, n_p, i_charge_cell_A, u_max_cell_V),
            pack_discharge_limit_A(ocv, r_ohm, fd, n_s, n_p, i_discharge_cell_A, u_min_cell_V))


@jitable
def pack_discharge_limit_A(ocv, r_ohm, fd, n_s, n_p, i_discharge_cell_A, u_min_cell_V):
    """I_max >= 0: the discharge current limit (cell current times the BMS factor ``fd``, cell voltage)."""
    return np.maximum(np.minimum(fd * i_discharge_cell_A * n_p, (ocv - u_min_cell_V * n_s) / r_ohm), 0.0)


@jitable
def pack_charge_limit_A(ocv, r_ohm, fc, n_s, n_p, i_charge_cell_A, u_max_cell_V):
    """I_min <= 0: the charge current limit (cell current times the BMS factor ``fc``, cell voltage)."""
    return np.minimum(np.maximum(-fc * i_charge_cell_A * n_p, (ocv - u_max_cell_V * n_s) / r_ohm), 0.0)


@jitable
def power_at_current_W(ocv, r_ohm, current_A):
    """Terminal power P = (OCV - R I) I."""
    return (ocv - r_ohm * current_A) * current_A


def energy_kWh(battery, soc_from_pct=100.0, soc_to_pct=0.0, n: int = 201):
    """Energy at open circuit between two SOCs: integral of OCV dQ."""
    soc = np.linspace(soc_to_pct, soc_from_pct, n)
    return float(np.trapezoid(ocv_V(battery, soc), soc) / 100.0 * battery.capacity_Ah / 1e3)


def resistance_each_ohm(battery, soc_pct, temperature_C):
    """:func:`resistance_ohm` of every (SOC, temperature) pair on its own: the table collapsed at each
    pair's temperature, as for a single state (to the bit; a series of temperatures otherwise takes
    the bilinear branch, which rounds differently). For batches of independent states (the shift
    sizing's charger ratings)."""
    t = np.clip(np.asarray(temperature_C, dtype=float), battery.r_temperature_C[0], battery.r_temperature_C[-1])
    rows = battery.r_cell_mOhm
    cols = np.stack([np.interp(t, battery.r_temperature_C, rows[:, j]) for j in range(rows.shape[1])], axis=-1)
    soc = np.broadcast_to(np.asarray(soc_pct, dtype=float), t.shape).ravel()
    cell = np.array([1e-3 * np.interp(s, battery.r_soc_pct, c) for s, c in zip(soc, cols.reshape(soc.size, -1))])
    return battery.cells_in_series / battery.cells_in_parallel * battery.resistance_scale * cell.reshape(t.shape)
