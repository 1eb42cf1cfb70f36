"""The compiled quasi-static engine's inputs, packed for :mod:`rigenergy.simulation.qss_kernel`:
every parameter set of a (batched) vehicle as one row of numbers, the component tables as
contiguous arrays, and the cycle's interval arrays; made once per vehicle / cycle object
(:func:`memo`). Plain numpy: the packing needs no numba (the kernel module imports it).
"""

from __future__ import annotations

import weakref

import numpy as np

from rigenergy.components import battery as bat
from rigenergy.components import torque_converter as tcm
from rigenergy.numerics.interp import segment_table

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

# the series the kernel writes (the others are cycle-level or constant and made by the caller)
SERIES = ("wheel_power_W", "brake_power_W", "inertia_power_W", "wheel_inertia_power_W", "aerodynamic_power_W",
          "rolling_power_W", "grade_power_W", "driveline_inertia_power_W", "loss_motor_W", "loss_inverter_W",
          "loss_transmission_friction_W", "loss_torque_converter_W", "loss_stage1_W", "loss_stage2_W",
          "loss_battery_W", "battery_internal_power_W", "battery_power_W", "battery_current_A",
          "battery_voltage_V", "battery_ocv_V", "soc_pct", "soc_end_pct", "motor_speed_radps", "motor_torque_Nm",
          "motor_electrical_power_W", "motor_mech_power_W", "lockup_engaged", "motor_torque_exceeded",
          "battery_current_exceeded")
_S = {name: i for i, name in enumerate(SERIES)}


_MEMO: dict = {}


def memo(obj, key, make):
    """``make()``, computed once per live object ``obj`` and ``key``. For the frozen dataclasses a
    run takes (vehicle, cycle): their fields cannot be reassigned and the library never writes
    into their arrays, and a changed copy (``dataclasses.replace``, ``with_values``) is a new
    object. The entry goes when ``obj`` does (weak reference). Arrays made here are read-only."""
    ent = _MEMO.get(id(obj))
    if ent is None or ent[0]() is not obj:
        ref = weakref.ref(obj, lambda r, i=id(obj): _MEMO.pop(i) if _MEMO.get(i, (None,))[0] is r else None)
        ent = _MEMO[id(obj)] = (ref, {})
    if key not in ent[1]:
        ent[1][key] = make()
    return ent[1][key]


def cycle_arrays(cycle):
    """(mean speed, acceleration, grade, length) of the cycle's intervals, contiguous, read-only
    (:func:`memo`)."""
    def make():
        out = tuple(np.ascontiguousarray(x, dtype=float) for x in
                    (cycle.mean_speed_mps, cycle.accel_mps2, cycle.interval_grade, cycle.dt_s))
        for a in out:
            a.setflags(write=False)
        return out
    return memo(cycle, "arrays", make)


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
    # bt: the cell OCV and the pack's R column as lines (knots, intercepts, slopes: numerics.interp.segment_table),
    # then the BMS's SOC table (knots, charge and discharge factors)
    lines = segment_table(b.ocv_soc_pct, b.ocv_cell_V) + segment_table(r_soc, r_col)
    bt = tuple(np.ascontiguousarray(x, dtype=float) for x in lines + bms)
    ts, tt, tz = emap.kernel_arrays()
    mt = (np.ascontiguousarray(ts, dtype=float), np.ascontiguousarray(tt, dtype=float),
          np.ascontiguousarray(tz, dtype=float), np.arange(len(ts)) * 1.0, np.arange(len(tt)) * 1.0,
          emap.table_loss_W is not None)
    shares = np.array([x.share for x in topo.branches], dtype=float)
    tc = tuple(np.ascontiguousarray(x, dtype=float) for x in tc)
    return P, shares, bt, has_bms_soc, tc, mt, dict(topo=topo, emap=emap, stage_names=[s for s, _ in br.stages])
