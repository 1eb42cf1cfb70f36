"""Dynamic (forward) simulation [thesis 2.2.2, 3.2.3-3.2.4], batched over parameter sets.

A driver PI controller follows the cycle's speed; a vehicle controller turns the driver's force
demand into a motor torque command within the motor envelope, the battery's current limits and
the regeneration rules, and asks the friction brakes for the rest; the driveline is integrated
with a fixed step (semi-implicit Euler, ``simulation.dynamic_dt_s``, 10 ms by default).

States per parameter set: vehicle speed, motor/pump speed (an independent state while the
torque converter's lockup clutch is open), the driver's integral, SOC and the clutch state.

- Driver: F = feedforward + kp*e + ki*int(e), e = v_ref - v. The feedforward (``driver_feedforward``)
  is the force the reference needs (inertia at the reference acceleration plus road load): the
  driver anticipates the cycle, as the thesis' AMESim driver does. Integral with anti-windup
  (frozen while the torque command saturates). At a standstill with a zero reference the vehicle
  is held by the brakes and the integral is reset.
  While the converter is open the torque command is divided by its current torque ratio psi(phi).
- Vehicle controller: T_cmd = F r / (ratio * n_motors), clipped to +-T_max(w); regeneration only
  with the clutch closed, below ``regen_soc_max_pct``, and within the battery's charge limits
  (torque limit from the admissible power over speed); negative demand the motor cannot take goes
  to the friction brakes (at most ``brake_max_decel_mps2`` times the mass).
- Lockup clutch: closes when the speed reaches ``engage_speed_kmh``, opens below
  ``disengage_speed_kmh``; engagement is instantaneous with angular momentum conserved, the
  kinetic energy lost is booked as the clutch loss (2.35); the vehicle's speed jump goes to the
  vehicle and wheel inertia terms, the pump side's to the driveline inertia.
- Torque split between motors is equal (a configured uneven split is refused here).

The time loop runs in a compiled numba kernel (:mod:`rigenergy.simulation.dynamic_kernel`; the
speed targets of issue 17, a batch of 100 over 45 minutes in 2 s, are out of reach of a Python loop:
benchmarks/bench_dynamic.py prints the before/after); it calls the same component functions the
quasi-static model uses, compiled.
Outputs are averaged over output intervals (the cycle's sample interval by default), so the
energies of the ledger are exact sums of the step energies.
"""


from __future__ import annotations

import numpy as np

from rigenergy.components import torque_converter as tcm
from rigenergy.simulation.cycle import Cycle
from rigenergy.components.driveline import motor_side_inertia_kgm2, topology, wheel_equivalent_mass_kg
from rigenergy.errors import SimulationError
from rigenergy.components.motor import EfficiencyMap
from rigenergy.parameters.vehicle import Vehicle
from rigenergy.simulation import dynamic_kernel as kernel
from rigenergy.simulation.dynamic_kernel import PARAMS, SIGNALS
from rigenergy.simulation.qss import SimulationResult
from rigenergy.units import KMH

_P = kernel._P
_S = kernel._S
_NS = kernel._NS


def _stages(vehicle: Vehicle):
    """(stage1, stage2) gears of one branch, motor side first; identity where absent, and names."""
    topo = topology(vehicle)
    stages = list(topo.branches[0].stages)
    ident = ("none", None)
    if len(stages) == 2:
        return stages[0], stages[1], topo
    if len(stages) == 1:
        name = stages[0][0]
        return (ident, stages[0], topo) if name == "differential" else (stages[0], ident, topo)
    return ident, ident, topo


def parameter_matrix(vehicle: Vehicle, batch: int) -> np.ndarray:
    """The kernel's (B, n_params) matrix; batched vehicle fields of shape (B, 1) broadcast in."""
    (n1, s1), (n2, s2), topo = _stages(vehicle)
    if len(set(b.share for b in topo.branches)) > 1:
        raise SimulationError("the dynamic model shares torque equally between motors; "
                              "remove driveline.torque_split or use --mode qss")
    emap = EfficiencyMap.from_motor(vehicle.motor)
    b = vehicle.battery
    dl = vehicle.driveline
    tc = dl.torque_converter if topo.has_torque_converter else None
    central = dl.configuration == "central"
    kmh = KMH

    def g(s, attr, default):
        return default if s is None else getattr(s, attr)

    cols = {
        "mass_kg": vehicle.mass_kg,
        "air_density_kgm3": vehicle.air_density_kgm3, "frontal_area_m2": vehicle.frontal_area_m2,
        "drag_coefficient": vehicle.drag_coefficient,
        "rolling_resistance": vehicle.rolling_resistance, "gravity_mps2": vehicle.gravity_mps2,
        "wheel_radius_m": vehicle.wheel_radius_m, "wheel_equivalent_mass_kg": wheel_equivalent_mass_kg(vehicle),
        "n_motors": topo.n_motors,
        "ratio1": g(s1, "ratio", 1.0), "eta1": g(s1, "efficiency", 1.0),
        "idle1_a": g(s1, "idle_loss_W_per_radps", 0.0), "idle1_b": g(s1, "idle_loss_W_per_radps2", 0.0),
        "ratio2": g(s2, "ratio", 1.0), "eta2": g(s2, "efficiency", 1.0),
        "idle2_a": g(s2, "idle_loss_W_per_radps", 0.0), "idle2_b": g(s2, "idle_loss_W_per_radps2", 0.0),
        "has_tc": 1.0 if tc is not None else 0.0,
        "tc_rho_d5": tcm.rho_d5(tc.fluid_density_kgm3, tc.pump_diameter_m) if tc is not None else 0.0,
        "engage_mps": tc.engage_speed_kmh * kmh if tc is not None else 0.0,
        "disengage_mps": tc.disengage_speed_kmh * kmh if tc is not None else 0.0,
        "j_motor_side_kgm2": motor_side_inertia_kgm2(vehicle),
        "coulomb_Nm": dl.transmission.coulomb_friction_Nm if central else 0.0,
        "viscous_Nms": dl.transmission.viscous_friction_Nms if central else 0.0,
        "t_max_Nm": emap.max_torque_Nm, "p_max_W": emap.max_power_W, "w_max_radps": emap.max_speed_radps,
        "kc": emap.copper_W_per_Nm2, "ki": emap.iron_W_per_radps, "kw": emap.windage_W_per_radps3,
        "c0": emap.constant_W, "eta_inv": vehicle.inverter_efficiency, "p_aux_W": vehicle.aux_power_W,
        "p_aux_bat_W": vehicle.aux_power_W / vehicle.dcdc_efficiency, "n_series": b.cells_in_series,
        "r_factor": b.cells_in_series / b.cells_in_parallel * b.resistance_scale * 1e-3,
        "capacity_Ah": b.capacity_Ah, "soc0_pct": b.initial_soc_pct,
        "i_discharge_max_A": b.cell.max_discharge_current_A * b.cells_in_parallel,
        "i_charge_max_A": b.cell.max_charge_current_A * b.cells_in_parallel,
        "u_min_V": b.cell.min_voltage_V * b.cells_in_series, "u_max_V": b.cell.max_voltage_V * b.cells_in_series,
        "kp": vehicle.controller.driver_kp_N_per_mps, "ki_driver": vehicle.controller.driver_ki_N_per_m,
        "feedforward": 1.0 if vehicle.controller.driver_feedforward else 0.0,
        "soc_regen_max_pct": vehicle.controller.regen_soc_max_pct,
        "brake_decel_mps2": vehicle.controller.brake_max_decel_mps2,
        "rc_r1_fraction": b.rc_r1_fraction, "rc_tau_s": b.rc_tau_s,
        "hysteresis_V": b.hysteresis_cell_V * b.cells_in_series, "hysteresis_rate_per_As": b.hysteresis_rate_per_Ah / 3600.0,
        "low_soc_gain": b.low_soc_gain, "low_soc_knee_pct": b.low_soc_knee_pct,
        "temp_coeff_per_K": b.temperature_coeff_per_K, "temp_reference_C": b.temperature_reference_C,
        "thermal_capacity_J_per_K": b.thermal_capacity_J_per_K, "thermal_resistance_K_per_W": b.thermal_resistance_K_per_W,
        "ambient_C": b.ambient_C, "temperature0_C": b.temperature_C,
        "kickdown_accel_mps2": vehicle.controller.kickdown_accel_mps2,
        "kickdown_max_speed_mps": vehicle.controller.kickdown_max_speed_kmh * kmh,
    }
    P = np.empty((batch, len(PARAMS)))
    for name, val in cols.items():
        P[:, _P[name]] = np.broadcast_to(np.asarray(val, dtype=float).reshape(-1), (batch,))
    if np.any(P[:, _P["j_motor_side_kgm2"]] <= 0) and tc is not None:
        raise SimulationError("the dynamic model needs a positive motor-side inertia with a torque converter")
    return P, (n1, n2), emap


def simulate_dynamic(vehicle: Vehicle, cycle: Cycle, *, batch: int | None = None, dt_s: float | None = None,
                     output_dt_s: float | None = None) -> SimulationResult:
    """Forward simulation; ``batch`` = B when ``vehicle`` holds (B, 1)-shaped batched fields.

    Returns series of shape (T_out,) or (B, T_out), averaged over output intervals of
    ``output_dt_s`` (default: the cycle's first sample interval).
    """
    dt = float(dt_s or vehicle.dynamic_dt_s)
    out_dt = float(output_dt_s or (cycle.time_s[1] - cycle.time_s[0]))
    n_sub = max(1, int(round(out_dt / dt)))
    out_dt = n_sub * dt
    n_out = int(np.floor(cycle.duration_s / out_dt + 1e-9))
    if n_out < 1:
        raise SimulationError(f"cycle '{cycle.name}' is shorter than one output interval ({out_dt} s)")
    t = cycle.time_s[0] + dt * np.arange(n_out * n_sub + 1)
    v_ref = np.interp(t, cycle.time_s, cycle.speed_mps)
    a_ref = np.append(np.diff(v_ref) / dt, 0.0)
    idx = np.clip(np.searchsorted(cycle.time_s, t, side="right") - 1, 0, len(cycle.grade) - 1)
    grade = cycle.grade[idx]
    B = 1 if batch is None else int(batch)
    P, (name1, name2), emap = parameter_matrix(vehicle, B)
    b = vehicle.battery
    tcp = vehicle.driveline.torque_converter
    if tcp is None:
        tc_phi = np.array([0.0, 1.0]); tc_psi = np.ones(2); tc_xi = np.array([1.0, 0.0])
    else:
        tc_phi, tc_psi, tc_xi = tcp.speed_ratio, tcp.torque_ratio, tcp.capacity_factor
    ts, tt, tz = emap.kernel_arrays()
    out = np.zeros((B, n_out, _NS))
    tab = kernel.tables(tc_phi, tc_psi, tc_xi, b.ocv_soc_pct, b.ocv_cell_V, b.r_temperature_C, b.r_soc_pct,
                        b.r_cell_mOhm, ts, tt, tz, emap.table_loss_W is not None)
    if B == 1:  # one parameter set: the serial kernel (compiles in 6.3 s against run_batch's 8.9 s, same numbers)
        kernel._run_one(P[0], v_ref, a_ref, grade, dt, n_sub, tab, out[0], np.zeros(_NS))
    else:
        kernel.run_batch(P, v_ref, a_ref, grade, dt, n_sub, tab, out)
    series = {}
    for name in SIGNALS:
        arr = out[:, :, _S[name]]
        series[name] = arr[0] if batch is None else arr
    stage_names = {"loss_stage1_W": name1, "loss_stage2_W": name2}
    for key, name in stage_names.items():
        val = series.pop(key)
        if name != "none":
            series[f"loss_{name}_W"] = val
    for name in ("gearbox", "differential", "planetary"):
        series.setdefault(f"loss_{name}_W", np.zeros_like(series["speed_mps"]))
    topo = topology(vehicle)
    meta = dict(n_motors=topo.n_motors, configuration=topo.configuration, dt_s=dt, output_dt_s=out_dt,
                motor_map=emap)
    return SimulationResult("dynamic", vehicle, cycle.name, cycle.time_s[0] + out_dt * np.arange(n_out),
                            np.full(n_out, out_dt), series, meta)
