"""Quasi-static (backward) simulation [thesis 2.2.1].

cycle -> wheel force -> through each motor's branch of gear stages (and the torque converter of
the central configuration) -> motor operating points -> electrical power -> inverters + DC-DC ->
battery current, voltage and SOC. Everything is vectorised over the cycle's intervals and over a
leading batch axis of parameter sets (see :func:`rigenergy.parameters.vehicle.batched`); the only iteration is
the fixed point between SOC and battery current (OCV and R depend on SOC), which converges in a
few vectorised passes.

Choices where the thesis is silent (also in docs/model.md):

- Lockup clutch: closed while the interval's mean speed is at or above ``engage_speed_kmh``;
  below it the converter works (launches). With the converter open, negative wheel torque is not
  passed back through it: the friction brakes take it.
- Motor-side inertia (rotor + transmission) is accelerated with the locked kinematics
  w_m = ratio * v / r in both clutch states.
- Regeneration is limited by the motor's envelope, the battery's charge-current and cell-voltage
  limits and ``regen_soc_max_pct``; the rest goes to the friction brakes. A motoring demand beyond
  the envelope is not clipped (the cycle is prescribed) but counted in the summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rigenergy.units import KMH
from rigenergy.components import battery as bat
from rigenergy.components import gears
from rigenergy.components import torque_converter as tcm
from rigenergy.components import chassis
from rigenergy.simulation.cycle import Cycle
from rigenergy.errors import BatteryLimitError
from rigenergy.components.driveline import (driveline_equivalent_mass_kg, motor_side_inertia_kgm2, topology,
                        wheel_equivalent_mass_kg)
from rigenergy.components.motor import EfficiencyMap
from rigenergy.parameters.vehicle import Vehicle, batch_size, batch_slice
from rigenergy.components.power_electronics import auxiliary_battery_power_W, dc_power_W



@dataclass
class SimulationResult:
    """Time series (per interval, shape (T,) or (B, T)) plus metadata; see :mod:`rigenergy.simulation.ledger`."""

    mode: str
    vehicle: Vehicle
    cycle_name: str
    time_s: np.ndarray          # interval start times
    dt_s: np.ndarray            # interval lengths
    series: dict = field(default_factory=dict)   # name -> array (W, V, A, %, ...)
    meta: dict = field(default_factory=dict)

    def energy_J(self, name: str):
        """Integral of a power series over the cycle (last axis)."""
        return np.sum(self.series[name] * self.dt_s, axis=-1)


def _bisect_torque(fun, lo, hi, target, n_iter: int = 40):
    """Vectorised bisection for fun(T) = target on [lo, hi], fun increasing in T."""
    lo = np.array(lo, dtype=float)
    hi = np.array(hi, dtype=float)
    for _ in range(n_iter):
        mid = 0.5 * (lo + hi)
        above = fun(mid) > target
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    return 0.5 * (lo + hi)


# Batches are simulated in row chunks of about this many (batch x time) elements: the working set
# then stays in cache (measured on 1 000 x 2 701: 1.04 s unchunked, 0.60 s in chunks of 20 rows).
CHUNK_ELEMENTS = 60_000


#: ``keep=ENERGY_ONLY``: the one series a batch of battery energies needs (no other is kept, so a
#: large batch stays small in memory).
ENERGY_ONLY = ("battery_internal_power_W",)


#: The engines of :func:`simulate_qss`: whole-cycle numpy passes with a fixed point on SOC, or the
#: compiled single pass of :mod:`rigenergy.simulation.qss_kernel` (numba, loaded only when asked for).
ENGINES = ("numpy", "compiled")

#: Every series of a result, in the order the result holds them (both engines).
SERIES_NAMES = ("wheel_power_W", "brake_power_W", "inertia_power_W", "wheel_inertia_power_W", "aerodynamic_power_W",
                "rolling_power_W", "grade_power_W", "driveline_inertia_power_W", "loss_motor_W", "loss_inverter_W",
                "loss_transmission_friction_W", "loss_torque_converter_W", "loss_gearbox_W", "loss_differential_W",
                "loss_planetary_W", "aux_power_W", "loss_dcdc_W", "loss_battery_W", "battery_internal_power_W",
                "battery_power_W", "battery_current_A", "battery_voltage_V", "battery_ocv_V", "soc_pct",
                "soc_end_pct", "speed_mps", "accel_mps2", "grade", "motor_speed_radps", "motor_torque_Nm",
                "motor_electrical_power_W", "motor_mech_power_W", "lockup_engaged", "motor_torque_exceeded",
                "battery_current_exceeded")


def simulate_qss(vehicle: Vehicle, cycle: Cycle, *, battery_temperature_C=None, soc0_pct=None,
                 soc_tol_pct: float = 1e-4, max_soc_iterations: int = 20, keep=None,
                 engine: str = "numpy") -> SimulationResult:
    """Backward simulation of ``vehicle`` over ``cycle``; never mutates its inputs.

    ``vehicle`` may be batched (:func:`rigenergy.parameters.vehicle.batched`); series then have shape (B, T).
    ``keep``: the names of the series to return (e.g. ``("battery_internal_power_W",)`` for the
    battery energy of a large batch); the others are dropped chunk by chunk, so a batch of 1 000
    does not hold (and concatenate) all ~40 series. Default: all series.
    ``engine``: ``"numpy"`` (default; SOC by a fixed point stopped at ``soc_tol_pct``) or
    ``"compiled"`` (one exact pass in numba; one battery temperature; ``soc_tol_pct`` and
    ``max_soc_iterations`` unused). The choice is the caller's, never whether numba is loaded.
    """
    if engine not in ENGINES:
        raise ValueError(f"simulate_qss(engine={engine!r}): expected one of {ENGINES}")
    if engine == "compiled":
        return _simulate_compiled(vehicle, cycle, battery_temperature_C, soc0_pct, keep)
    n_batch = batch_size(vehicle)
    n_t = len(cycle.time_s) - 1
    rows = max(1, CHUNK_ELEMENTS // max(n_t, 1))
    opts = dict(battery_temperature_C=battery_temperature_C, soc0_pct=soc0_pct, soc_tol_pct=soc_tol_pct,
                max_soc_iterations=max_soc_iterations)
    if n_batch is not None and n_batch > rows and np.ndim(soc0_pct) == 0 and np.ndim(battery_temperature_C) == 0:
        return _chunked(vehicle, cycle, n_batch, rows, keep, opts)
    return _simulate_qss(vehicle, cycle, keep=keep, **opts)


def _chunked(vehicle: Vehicle, cycle: Cycle, n_batch: int, rows: int, keep, opts) -> SimulationResult:
    """A large batch in row chunks (the working set stays in cache); each chunk's series are
    written into preallocated (B, T) arrays, only the ``keep`` ones."""
    n_t = len(cycle.time_s) - 1
    series: dict = {}
    eq_mass = []
    iterations = 0
    first = None
    for i in range(0, n_batch, rows):
        part = _simulate_qss(batch_slice(vehicle, slice(i, i + rows)), cycle, keep=keep, **opts)
        n_rows = batch_size(part.vehicle)
        if first is None:
            first = part
            series = {k: np.empty((n_batch, n_t), dtype=np.result_type(v)) for k, v in part.series.items()}
        for k, v in part.series.items():
            series[k][i:i + n_rows] = v
        iterations = max(iterations, part.meta["soc_iterations"])
        eq_mass.append(np.broadcast_to(np.asarray(part.meta["equivalent_mass_kg"]), (n_rows, 1)))
        part.series = None
    meta = dict(first.meta, soc_iterations=iterations, chunks=len(eq_mass))
    meta["equivalent_mass_kg"] = np.concatenate(eq_mass)
    return SimulationResult("qss", vehicle, cycle.name, first.time_s, first.dt_s, series, meta)


class _State:
    """What the phases of one backward run share (arrays of the common (batch, time) shape)."""

    def __init__(self, vehicle: Vehicle, cycle: Cycle):
        self.vehicle = vehicle
        self.cycle = cycle
        self.b = vehicle.battery
        self.emap = EfficiencyMap.from_motor(vehicle.motor)
        self.topo = topology(vehicle)


def _simulate_qss(vehicle: Vehicle, cycle: Cycle, *, battery_temperature_C, soc0_pct, soc_tol_pct,
                  max_soc_iterations, keep=None) -> SimulationResult:
    """One backward run (no chunking): wheel side, clutch, driveline branches, SOC fixed point,
    forward accounting, series."""
    st = _State(vehicle, cycle)
    _wheel_side(st, soc0_pct, battery_temperature_C)
    _clutch_state(st)
    st.branch_out = [_backward_branch(st, br) for br in st.topo.branches]
    _soc_fixed_point(st, battery_temperature_C, soc0_pct, soc_tol_pct, max_soc_iterations)
    if _needs_forward(keep):
        _forward_accounting(st)
    meta = dict(n_motors=st.topo.n_motors, configuration=st.topo.configuration, soc_iterations=st.iterations,
                soc0_pct=st.soc0, equivalent_mass_kg=st.m + st.m_wheel + driveline_equivalent_mass_kg(vehicle),
                motor_map=st.emap)
    return SimulationResult("qss", vehicle, cycle.name, cycle.time_s[:-1], cycle.dt_s, _series(st, keep), meta)


def _wheel_side(st: _State, soc0_pct, battery_temperature_C) -> None:
    """Wheel force and power (2.1), (2.3), (2.4), and the common (batch, time) shape."""
    vehicle, cycle = st.vehicle, st.cycle
    st.v = v = cycle.mean_speed_mps
    st.a = a = cycle.accel_mps2
    st.grade = grade = cycle.interval_grade
    st.m = m = vehicle.mass_kg
    terms = chassis.road_load_terms_N(v, grade, m, vehicle.rolling_resistance, vehicle.air_density_kgm3,
                                      vehicle.frontal_area_m2, vehicle.drag_coefficient, vehicle.gravity_mps2)
    st.f_aero, st.f_roll, st.f_grade = terms
    st.m_wheel = wheel_equivalent_mass_kg(vehicle)
    st.f_inertia = m * a
    st.f_wheel_inertia = st.m_wheel * a
    f_wheel = chassis.wheel_force_N(st.f_inertia + st.f_wheel_inertia, terms)
    p_wheel = f_wheel * v
    w_wheel = v / vehicle.wheel_radius_m
    st.moving = v > 0.0
    # broadcast everything to the common (batch, time) shape
    n_b = batch_size(vehicle)
    for extra in (soc0_pct, battery_temperature_C):
        if np.ndim(extra) == 2 and n_b is None:
            n_b = np.shape(extra)[0]
    st.shape = shape = (len(v),) if n_b is None else (n_b, len(v))
    st.p_wheel = np.broadcast_to(p_wheel, shape)
    st.w_wheel = np.broadcast_to(w_wheel, shape)
    st.a_b = np.broadcast_to(a, shape)


def _clutch_state(st: _State) -> None:
    """Lock-up clutch state (central configuration only): engaged at and above the engage speed."""
    if st.topo.has_torque_converter:
        tcp = st.vehicle.driveline.torque_converter
        st.locked = np.broadcast_to(st.v >= tcp.engage_speed_kmh * KMH, st.shape)
        st.rho_d5 = tcm.rho_d5(tcp.fluid_density_kgm3, tcp.pump_diameter_m)
        st.tc_inv = tcm.inverse_table(tcp)
    else:
        st.locked = np.ones(st.shape, dtype=bool)


def _backward_branch(st: _State, br) -> dict:
    """One motor's branch, backward from its share of the wheel power through the gear stages and
    the torque converter to the motor shaft (friction and driveline inertia added)."""
    vehicle, shape, moving = st.vehicle, st.shape, st.moving
    p = br.share * st.p_wheel
    w = st.w_wheel
    stage_loss = {}
    stage_speeds = []
    for name, gear in reversed(br.stages):
        w_in = gears.input_speed_radps(w, gear.ratio)
        p_in = gears.input_power_W(p, w_in, gear.efficiency, gear.idle_loss_W_per_radps, gear.idle_loss_W_per_radps2)
        p_in = np.where(moving, p_in, 0.0)
        stage_loss[name] = p_in - p
        stage_speeds.append((name, gear, w_in))
        p, w = p_in, w_in
    w_t = w                       # speed at the motor side of the stages (turbine side)
    p_t = p
    # torque converter (central): pump operating point while open
    if st.topo.has_torque_converter:
        t_t = np.where(w_t > 0, p_t / np.where(w_t > 0, w_t, 1.0), 0.0)
        w_m = w_t.copy()
        t_shaft = t_t.copy()
        open_ = ~st.locked & np.broadcast_to(moving, shape)
        if np.any(open_):  # solve the converter only where it works
            w_p_open, t_p_open, _ = st.tc_inv.pump_point(t_t[open_], w_t[open_],
                                                         np.broadcast_to(st.rho_d5, shape)[open_])
            w_m[open_] = w_p_open
            t_shaft[open_] = t_p_open
    else:
        w_m = w_t
        t_shaft = np.where(w_t > 0, p_t / np.where(w_t > 0, w_t, 1.0), 0.0)
    alpha_m = br.ratio * st.a_b / vehicle.wheel_radius_m
    t_inertia = motor_side_inertia_kgm2(vehicle) * alpha_m * np.where(moving, 1.0, 0.0)
    if vehicle.driveline.configuration == "central":
        trans = vehicle.driveline.transmission
        t_fric = np.where(w_m > 0, trans.coulomb_friction_Nm + trans.viscous_friction_Nms * w_m, 0.0)
    else:
        t_fric = np.zeros(shape)
    t_motor = t_shaft + t_inertia + t_fric
    return dict(br=br, stage_loss=stage_loss, stage_speeds=stage_speeds, w_t=w_t, p_t=p_t, w_m=w_m,
                t_shaft=t_shaft, t_inertia=t_inertia, t_fric=t_fric, t_motor=t_motor,
                t_limit=st.emap.torque_limit_Nm(w_m))


def _electrical(st: _State, t_limit_lo):
    """Per-branch regen-limited motor torque, electrical and DC powers; returns the battery power."""
    p_dc_tot = st.p_aux_bat
    for bo in st.branch_out:
        t_lo = t_limit_lo(bo)
        t_m = np.maximum(bo["t_motor"], t_lo)
        bo["t_motor_used"] = t_m
        bo["p_e"] = st.emap.electrical_power_W(t_m, bo["w_m"])
        bo["p_dc"] = dc_power_W(bo["p_e"], st.vehicle.inverter_efficiency)
        p_dc_tot = p_dc_tot + bo["p_dc"]
    return p_dc_tot


def _envelope_lo(st: _State):
    """The lowest motor torque of each branch: the envelope, and no regeneration through an open
    converter (within the envelope even then)."""
    def lo(bo):
        t_env = -bo["t_limit"]
        if st.topo.has_torque_converter:
            t_env = np.where(st.locked, t_env, np.maximum(bo["t_inertia"] + bo["t_fric"], t_env))
        return t_env
    return lo


def _regen_lo(st: _State, allow_regen):
    """:func:`_envelope_lo` where regeneration is allowed; elsewhere the motor only coasts (zero
    torque at the shaft)."""
    envelope_lo = _envelope_lo(st)

    def lo(bo):
        env = envelope_lo(bo)
        return np.where(allow_regen, env, np.maximum(bo["t_inertia"] + bo["t_fric"], env))
    return lo


def _soc_fixed_point(st: _State, battery_temperature_C, soc0_pct, soc_tol_pct, max_soc_iterations) -> None:
    """The fixed point between SOC and battery current (OCV and R depend on SOC)."""
    vehicle, b, dt = st.vehicle, st.b, st.cycle.dt_s
    st.p_aux_bat = np.broadcast_to(auxiliary_battery_power_W(vehicle.aux_power_W, vehicle.dcdc_efficiency), st.shape)
    temp = b.temperature_C if battery_temperature_C is None else battery_temperature_C
    st.soc0 = soc0 = b.initial_soc_pct if soc0_pct is None else soc0_pct
    soc_max_regen = vehicle.controller.regen_soc_max_pct
    moving_b = np.broadcast_to(st.moving, st.shape)
    # first guess of the SOC trajectory: coulomb counting of P / OCV(SOC0), no resistance; it
    # saves one full pass of the fixed point below
    p_guess = _electrical(st, _envelope_lo(st))
    soc = bat.soc_at_starts_pct(soc0, p_guess / bat.ocv_V(b, np.asarray(soc0, dtype=float)), dt, b.capacity_Ah)
    resistance = bat.resistance_function(b, temp)
    iterations = 0
    p_bat_all = p_guess
    any_regen = bool(np.any(p_bat_all < 0.0))
    limited = False  # whether a previous pass changed the torques in place
    i_min = None
    for iterations in range(1, max_soc_iterations + 1):
        if np.max(soc) < soc_max_regen:
            allow_all = True
        else:
            allow_regen = (soc < soc_max_regen) | ~moving_b
            allow_all = bool(allow_regen.all())
        if allow_all and not limited:
            p_bat = p_bat_all
        else:
            p_bat = _electrical(st, _regen_lo(st, allow_regen if not allow_all else True))
        ocv = bat.ocv_V(b, soc)
        rr = resistance(soc)
        i_min = None  # this pass's charge limit, where regeneration is checked
        if (p_bat is not p_bat_all or any_regen) and np.any(p_bat < 0.0):
            i_min = bat.charge_limit_A(b, ocv, rr, soc, temp)  # with the BMS's derating
            p_min = bat.power_at_current_W(ocv, rr, i_min)
            over = p_bat < p_min - 1e-9
            if np.any(over):
                # regeneration beyond what the pack accepts: reduce the regen torque to meet p_min
                p_bat = _limit_regen(st.branch_out, st.p_aux_bat, p_min, over, st.emap, vehicle)
                limited = True
        current = _current(p_bat, ocv, rr, st.cycle, st.branch_out)
        soc_new = bat.soc_at_starts_pct(soc0, current, dt, b.capacity_Ah)
        change = np.max(np.abs(soc_new - soc))
        if change < soc_tol_pct:
            break
        soc = soc_new
        i_min = None  # (evaluated at the previous iterate)
    # `soc` is the iterate OCV and R were evaluated at; coulomb counting of the resulting current
    # differs from it by less than soc_tol_pct (each pass contracts the change about 150-fold)
    st.iterations, st.soc, st.p_bat, st.ocv, st.rr, st.current = iterations, soc, p_bat, ocv, rr, current
    st.u = bat.terminal_voltage_V(ocv, rr, current)
    st.soc_end = bat.soc_after_pct(soc0, current, dt, b.capacity_Ah)  # coulomb count of the final current
    # the pack's limits at `soc` (:func:`battery.current_limits_A`; the last pass's charge limit reused)
    st.i_lo = bat.charge_limit_A(b, ocv, rr, soc, temp) if i_min is None else i_min
    st.i_hi = bat.discharge_limit_A(b, ocv, rr, soc, temp)


def _forward_accounting(st: _State) -> None:
    """Brakes and per-component losses, forward from the torque actually used."""
    shape, moving, locked = st.shape, st.moving, st.locked
    has_tc = st.topo.has_torque_converter
    st.p_brake = np.zeros(shape)
    zero = np.zeros(shape)
    losses = dict.fromkeys(("motor", "inverter", "transmission_friction", "torque_converter",
                            "gearbox", "differential", "planetary"), zero)
    st.p_driveline_inertia = zero
    st.motor_t = []
    for bo in st.branch_out:
        t_m = bo["t_motor_used"]
        w_m = bo["w_m"]
        losses["motor"] = losses["motor"] + bo["p_e"] - t_m * w_m
        losses["inverter"] = losses["inverter"] + bo["p_dc"] - bo["p_e"]
        losses["transmission_friction"] = losses["transmission_friction"] + bo["t_fric"] * w_m
        st.p_driveline_inertia = st.p_driveline_inertia + bo["t_inertia"] * w_m
        t_shaft = t_m - bo["t_inertia"] - bo["t_fric"]
        if has_tc:
            # the clutch passes the pump power; the open converter passes only positive torque
            p_pump = t_shaft * w_m
            p_t = np.where(locked, p_pump, np.maximum(bo["p_t"], 0.0))
            losses["torque_converter"] = losses["torque_converter"] + p_pump - p_t
        else:
            p_t = t_shaft * w_m
        # forward through the stages to the wheel
        p = p_t
        for name, gear, w_in in reversed(bo["stage_speeds"]):
            p_out = gears.output_power_W(p, w_in, gear.efficiency, gear.idle_loss_W_per_radps, gear.idle_loss_W_per_radps2)
            p_out = np.where(moving, p_out, 0.0)
            losses[name] = losses[name] + p - p_out
            p = p_out
        # what the driveline does not deliver of the wheel demand, the friction brakes absorb;
        # elsewhere the two agree (to rounding) and the brake power is exactly zero
        braking = t_m > bo["t_motor"] + 1e-12
        if has_tc:
            braking = braking | (~locked & (bo["p_t"] < 0.0))
        st.p_brake = st.p_brake + np.where(braking, bo["br"].share * st.p_wheel - p, 0.0)
        st.motor_t.append(t_m)
    st.losses = losses


_FORWARD = ("brake_power_W", "driveline_inertia_power_W", "motor_torque_Nm")  # need _forward_accounting


def _needs_forward(keep) -> bool:
    return keep is None or any(k in _FORWARD or (k.startswith("loss_") and k not in ("loss_dcdc_W", "loss_battery_W"))
                               for k in keep)


def _series(st: _State, keep=None) -> dict:
    """The result's time series (names and units: :mod:`rigenergy.simulation.ledger`); only the
    ones named in ``keep`` are computed (all with ``keep=None``)."""
    shape, v, vehicle = st.shape, st.v, st.vehicle

    def aux():
        return np.broadcast_to(np.asarray(vehicle.aux_power_W, dtype=float), shape)

    def exceeded():
        out = np.zeros(shape, dtype=bool)
        for bo in st.branch_out:
            out |= bo["t_motor"] > bo["t_limit"] + 1e-9
        return out.astype(float)

    make = {
        "wheel_power_W": lambda: st.p_wheel,
        "brake_power_W": lambda: st.p_brake,
        "inertia_power_W": lambda: np.broadcast_to(st.f_inertia * v, shape),
        "wheel_inertia_power_W": lambda: np.broadcast_to(st.f_wheel_inertia * v, shape),
        "aerodynamic_power_W": lambda: np.broadcast_to(st.f_aero * v, shape),
        "rolling_power_W": lambda: np.broadcast_to(st.f_roll * v, shape),
        "grade_power_W": lambda: np.broadcast_to(st.f_grade * v, shape),
        "driveline_inertia_power_W": lambda: st.p_driveline_inertia,
    }
    for k in ("motor", "inverter", "transmission_friction", "torque_converter", "gearbox", "differential", "planetary"):
        make[f"loss_{k}_W"] = (lambda k=k: st.losses[k])
    make.update({
        "aux_power_W": aux,
        "loss_dcdc_W": lambda: st.p_aux_bat - aux(),
        "loss_battery_W": lambda: st.current * st.current * st.rr,
        "battery_internal_power_W": lambda: st.ocv * st.current,
        "battery_power_W": lambda: st.p_bat,
        "battery_current_A": lambda: st.current,
        "battery_voltage_V": lambda: st.u,
        "battery_ocv_V": lambda: st.ocv,
        "soc_pct": lambda: st.soc,
        "soc_end_pct": lambda: st.soc_end,
        "speed_mps": lambda: np.broadcast_to(v, shape),
        "accel_mps2": lambda: st.a_b,
        "grade": lambda: np.broadcast_to(st.grade, shape),
        "motor_speed_radps": lambda: st.branch_out[0]["w_m"],
        "motor_torque_Nm": lambda: st.motor_t[0],
        "motor_electrical_power_W": lambda: sum(bo["p_e"] for bo in st.branch_out),
        "motor_mech_power_W": lambda: sum(bo["t_motor_used"] * bo["w_m"] for bo in st.branch_out),
        "lockup_engaged": lambda: st.locked.astype(float),
        "motor_torque_exceeded": exceeded,
        "battery_current_exceeded": lambda: ((st.current > st.i_hi + 1e-9) | (st.current < st.i_lo - 1e-9)).astype(float),
    })
    return {k: make[k]() for k in _kept(keep)}


def _kept(keep) -> tuple:
    """The series a result holds, in :data:`SERIES_NAMES` order: all of them, or the ``keep`` ones
    (both engines; an unknown name raises)."""
    if keep is None:
        return SERIES_NAMES
    names = tuple(keep)
    unknown = [k for k in names if k not in SERIES_NAMES]
    if unknown:
        raise KeyError(f"simulate_qss(keep=...): unknown series {unknown}; expected some of {sorted(SERIES_NAMES)}")
    return names


def _simulate_compiled(vehicle: Vehicle, cycle: Cycle, battery_temperature_C, soc0_pct, keep) -> SimulationResult:
    """``engine="compiled"``: the kernel's series plus the cycle-level and constant ones."""
    from rigenergy.simulation import qss_driver  # numba only where the compiled engine runs
    from rigenergy.simulation.qss_pack import cycle_arrays, memo

    b = vehicle.battery
    temp = b.temperature_C if battery_temperature_C is None else battery_temperature_C
    if np.ndim(temp) != 0:
        raise ValueError("simulate_qss(engine='compiled'): expected one battery temperature (a number), "
                         f"got an array of shape {np.shape(temp)}; use engine='numpy' for a temperature series")
    soc0 = b.initial_soc_pct if soc0_pct is None else soc0_pct
    names = _kept(keep)
    n_b = memo(vehicle, "batch_size", lambda: batch_size(vehicle))
    if n_b is None and np.size(soc0) > 1:
        n_b = np.size(soc0)
    arrays = cycle_arrays(cycle)
    series, extra = qss_driver.run(vehicle, arrays, cycle.name, n_b, names, _needs_forward(keep), float(temp), soc0)
    const = _constant_series(vehicle, cycle, arrays, n_b)
    out = {k: series[k] if k in series else const(k) for k in names}
    meta = dict(memo(vehicle, "meta", lambda: _compiled_meta(vehicle, extra)), soc0_pct=soc0)
    return SimulationResult("qss", vehicle, cycle.name, cycle.time_s[:-1], arrays[3], out, meta)


def _compiled_meta(vehicle: Vehicle, extra: dict) -> dict:
    """The compiled result's metadata that depends on the vehicle alone."""
    topo = extra["topo"]
    mass = vehicle.mass_kg + wheel_equivalent_mass_kg(vehicle) + driveline_equivalent_mass_kg(vehicle)
    if isinstance(mass, np.ndarray):  # a batch's (B, 1) masses, shared by its results: read-only
        mass.setflags(write=False)
    return dict(n_motors=topo.n_motors, configuration=topo.configuration, soc_iterations=1,
                equivalent_mass_kg=mass, motor_map=extra["emap"], engine="compiled")


def _constant_series(vehicle: Vehicle, cycle: Cycle, arrays, n_b):
    """``name -> array`` for the compiled result's series the kernel does not write: the cycle's
    (speed, acceleration, grade), the auxiliaries' and the DC-DC's (constant over the cycle) and
    the zero losses of the stages the driveline lacks. Read-only views, made once per cycle object
    and auxiliary load (:func:`rigenergy.simulation.qss_pack.memo`, keyed by the exact bits of
    the load and of its battery-side power) when both are one number; the numpy engine's zero
    losses are writeable arrays, these are not."""
    from rigenergy.simulation.qss_pack import memo

    shape = (len(arrays[0]),) if n_b is None else (n_b, len(arrays[0]))
    aux, aux_bat = vehicle.aux_power_W, auxiliary_battery_power_W(vehicle.aux_power_W, vehicle.dcdc_efficiency)

    def make():
        a = np.asarray(aux, dtype=float)
        return {"aux_power_W": np.broadcast_to(a, shape), "loss_dcdc_W": np.broadcast_to(aux_bat - a, shape),
                "speed_mps": np.broadcast_to(arrays[0], shape), "accel_mps2": np.broadcast_to(arrays[1], shape),
                "grade": np.broadcast_to(arrays[2], shape), None: np.broadcast_to(np.zeros(()), shape)}

    if np.ndim(aux) == 0 and np.ndim(aux_bat) == 0:
        table = memo(cycle, ("constant series", n_b, float(aux).hex(), float(aux_bat).hex()), make)
    else:  # a batched load or DC-DC efficiency
        table = make()
    return lambda name: table.get(name, table[None])


def _current(p_bat, ocv, rr, cycle, branch_out):
    """Battery current; a power beyond the pack's limit names the likely cause."""
    try:
        return bat.current_from_power_A(p_bat, ocv, rr, where=f" in cycle '{cycle.name}'")
    except BatteryLimitError as exc:
        over = sum(int(np.count_nonzero(bo["t_motor"] > bo["t_limit"] + 1e-9)) for bo in branch_out)
        if over:
            raise BatteryLimitError(f"{exc}. The motor torque demand also exceeds the motor's envelope in {over} "
                                    f"intervals: the motor is too small for this vehicle and cycle") from None
        raise


def _limit_regen(branch_out, p_aux_bat, p_min, over, emap, vehicle):
    """Raise the (negative) regen torque where the pack cannot take the power; returns p_bat."""
    n = len(branch_out)
    p_dc_target = (p_min - p_aux_bat) / n   # equal share of the admissible DC power per branch
    p_bat = p_aux_bat
    for bo in branch_out:
        t_used = bo["t_motor_used"]
        w = bo["w_m"]
        fun = lambda t: dc_power_W(emap.electrical_power_W(t, w), vehicle.inverter_efficiency)
        t_new = _bisect_torque(fun, t_used, np.zeros_like(t_used), p_dc_target)
        t_m = np.where(over, np.maximum(t_new, t_used), t_used)
        bo["t_motor_used"] = t_m
        bo["p_e"] = emap.electrical_power_W(t_m, w)
        bo["p_dc"] = dc_power_W(bo["p_e"], vehicle.inverter_efficiency)
        p_bat = p_bat + bo["p_dc"]
    return p_bat
