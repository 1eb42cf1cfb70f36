"""One shift, period after period: energy, heat, limits and ageing.

Tram legs go through the project's quasi-static model (:func:`rigenergy.simulation.qss.simulate_qss`)
on their cycle, twice: the first pass gives the pack heat and so the pack temperatures and the
cooling loop's electric power at every sample; the second adds that power to the auxiliary load
(through the DC-DC converter) and takes the pack resistance at the first pass' temperatures. The
reported temperatures are those of the second pass' heat.

Drilling, charging and idle periods are stepped at ``settings.step_s``: the grid supplies the
drilling load first; the charger (:mod:`rigenergy.components.charger`) feeds the DC bus, whose
auxiliary and cooling loads come first and whose remainder charges the pack up to the CC-CV limit,
the commanded charging power and ``soc_max_pct``. The step function works on arrays of states,
so that the charging DP simulates a whole grid of starting SOCs and power levels at once.

Per step the ledger is kept in W: grid + battery (OCV x I, discharge positive) = wheels (net
road-load and inertia work) + losses (driveline, battery I^2 R, DC-DC, charger, brakes) + drilling
+ auxiliaries + cooling. A limit that is crossed raises :class:`~rigenergy.errors.ShiftInfeasibleError`
naming the period, the time into the shift and the limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from rigenergy.components import ageing
from rigenergy.components import battery as bat
from rigenergy.components import charger as chg
from rigenergy.components import thermal
from rigenergy.components.power_electronics import auxiliary_battery_power_W
from rigenergy.errors import BatteryLimitError, ShiftInfeasibleError
from rigenergy.parameters.vehicle import with_values
from rigenergy.simulation.ledger import LOSSES, TERMS
from rigenergy.simulation.qss import simulate_qss
from rigenergy.study.shift import machine as mach
from rigenergy.study.shift.description import Period, Shift
from rigenergy.units import J_PER_KWH, S_PER_H

#: The ledger's columns (W): sources, then uses.
SOURCES = ("grid_W", "battery_W")
USES = ("wheels_W", "losses_W", "drilling_W", "auxiliary_W", "cooling_W")
#: Relative tolerance on limits (round-off of the coulomb count and the filters).
LIMIT_TOL = 1e-9


@dataclass
class State:
    """SOC and temperatures at a step's start (floats, or arrays for a batch of states)."""

    soc_pct: object
    battery_C: object
    motor_C: object


@dataclass
class ShiftResult:
    frame: pd.DataFrame             # one row per step (time series, ledger columns in W)
    periods: list = field(default_factory=list)
    ledger: dict = field(default_factory=dict)
    ageing: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)


# ============================================================================ tram legs

def _uniform(cycle):
    dt = cycle.dt_s
    return cycle if np.ptp(dt) <= 1e-9 * dt[0] else cycle.resampled(1.0 / float(np.median(dt)))


def _qss(vehicle, cycle, period: Period, t0_s: float, state: State, temperature_C):
    try:
        return simulate_qss(vehicle, cycle, battery_temperature_C=temperature_C, soc0_pct=float(state.soc_pct))
    except BatteryLimitError as exc:
        raise ShiftInfeasibleError(period.name, t0_s, "battery power", str(exc)) from None


def tram(m: mach.Machine, period: Period, state: State, t0_s: float, strict: bool = True) -> tuple[dict, State]:
    """A tram leg: two quasi-static passes (see the module text), temperatures, checks, ledger."""
    vehicle = m.vehicle
    if period.payload_kg:
        vehicle = with_values(vehicle, {"mass_kg": vehicle.mass_kg + period.payload_kg})
    cycle = _uniform(period.cycle)
    dt = float(cycle.dt_s[0])
    b = vehicle.battery
    t_start = float(state.battery_C)
    first = _qss(vehicle, cycle, period, t0_s, state, t_start)
    s1 = first.series
    heat1 = mach.heat_W(m, s1["battery_current_A"], bat.resistance_ohm(b, s1["soc_pct"], t_start), t_start)
    t1 = mach.battery_series_C(m, t_start, heat1, dt)
    q_removed, cooling = mach.cooling_W(m, t1[:-1])
    second = _qss(with_values(vehicle, {"aux_power_W": vehicle.aux_power_W + cooling}), cycle, period, t0_s, state,
                  t1[:-1])
    s = second.series
    heat = mach.heat_W(m, s["battery_current_A"], bat.resistance_ohm(b, s["soc_pct"], t1[:-1]), t1[:-1])
    t_bat = mach.battery_series_C(m, t_start, heat, dt)
    motor_heat = s["loss_motor_W"] + s["loss_inverter_W"]
    t_mot = mach.motor_series_C(m, float(state.motor_C), motor_heat, dt)
    n = len(cycle.dt_s)
    rows = {
        "time_s": t0_s + cycle.time_s[:-1] - cycle.time_s[0], "dt_s": cycle.dt_s,
        "soc_pct": s["soc_pct"], "battery_C": t_bat[:-1], "motor_C": t_mot[:-1],
        "grid_W": np.zeros(n), "battery_W": s["battery_internal_power_W"],
        "wheels_W": sum(s[f"{k}_power_W"] for k in TERMS),
        "losses_W": sum(s[f"loss_{k}_W"] for k in LOSSES if f"loss_{k}_W" in s) - s["brake_power_W"],
        "drilling_W": np.zeros(n), "auxiliary_W": s["aux_power_W"] - cooling, "cooling_W": cooling,
        "battery_current_A": s["battery_current_A"], "battery_terminal_W": s["battery_power_W"],
        "charge_W": np.zeros(n), "heat_removed_W": q_removed, "speed_mps": s["speed_mps"],
    }
    end = State(float(s["soc_end_pct"][-1]), float(t_bat[-1]), float(t_mot[-1]))
    if strict:
        _check_tram(m, period, rows, s, t_bat, t_mot)
    return rows, end


def _check_tram(m: mach.Machine, period: Period, rows, s, t_bat, t_mot) -> None:
    st = m.settings
    soc_end = s["soc_end_pct"]
    low = soc_end < st.soc_min_pct * (1 - LIMIT_TOL)
    if np.any(low):
        k = int(np.argmax(low))
        raise ShiftInfeasibleError(period.name, rows["time_s"][k] + rows["dt_s"][k], "SOC window",
                                   f"SOC falls to {soc_end[k]:.2f} %, below soc_min_pct {st.soc_min_pct:g} %")
    _check_battery_temperature(m, period, rows["time_s"] + rows["dt_s"], t_bat[1:])
    mt = st.thermal.motor
    factor = thermal.derating_factor(t_mot[:-1], mt.derate_start_C, mt.derate_zero_C)
    w = s["motor_speed_radps"]
    limit = factor * m.emap.torque_limit_Nm(w)
    over = s["motor_torque_Nm"] > limit * (1 + LIMIT_TOL) + LIMIT_TOL
    if np.any(over):
        k = int(np.argmax(over))
        what = "temperature" if factor[k] < 1.0 else "motor torque"
        raise ShiftInfeasibleError(period.name, rows["time_s"][k], what,
                                   f"the motor needs {s['motor_torque_Nm'][k]:.0f} N*m; at {t_mot[k]:.1f} degC it is "
                                   f"derated to {100 * factor[k]:.0f} % of its envelope, {limit[k]:.0f} N*m")


def _check_battery_temperature(m, period, times_s, temps_C) -> None:
    t_max = m.settings.thermal.battery.max_temperature_C
    hot = np.asarray(temps_C) > t_max * (1 + LIMIT_TOL)
    if np.any(hot):
        k = int(np.argmax(hot))
        raise ShiftInfeasibleError(period.name, float(np.asarray(times_s)[k]), "temperature",
                                   f"the pack reaches {np.asarray(temps_C)[k]:.2f} degC, above max_temperature_C "
                                   f"{t_max:g} degC")


# ============================================================================ drilling, charging, idle

def stepped_period(m: mach.Machine, period: Period, state: State, t0_s: float, charge_cmd_W=np.inf,
                   strict: bool = True, resistance=bat.resistance_ohm) -> tuple[dict, State, dict]:
    """A drill, charge or idle period in steps of ``settings.step_s`` (the last one shorter).

    ``state`` and ``charge_cmd_W`` (terminal charging power asked of the charger, inf = as much as it
    gives) may be arrays that broadcast: the rows are then arrays of that shape per step. Returns
    (rows: name -> list over steps, end state, checks: soc/temperature violations and peak values).
    With ``strict`` a violated limit raises :class:`ShiftInfeasibleError`. ``resistance(battery, soc,
    temperature)`` gives the pack resistance (:func:`per_state_resistance_ohm`: as each state alone).
    """
    st = m.settings
    b = m.vehicle.battery
    n = max(1, int(np.ceil(period.duration_s / st.step_s - 1e-9)))
    edges = np.minimum(np.arange(n + 1) * st.step_s, period.duration_s)
    soc = np.asarray(state.soc_pct, dtype=float) + np.zeros(np.shape(charge_cmd_W))
    t_b = np.asarray(state.battery_C, dtype=float) + np.zeros_like(soc)
    t_m = np.asarray(state.motor_C, dtype=float) + np.zeros_like(soc)
    rows: dict = {k: [] for k in ROW_KEYS}
    checks = dict(soc_ok=np.ones(soc.shape, bool), temperature_ok=np.ones(soc.shape, bool),
                  peak_battery_C=t_b.copy(), min_soc_pct=soc.copy(), cycle_virtual=np.zeros_like(soc),
                  calendar_virtual=np.zeros_like(soc))
    drilling = period.drilling_power_W(edges[:-1])
    if period.connected and np.any(drilling > period.grid_power_W * (1 + LIMIT_TOL)):
        k = int(np.argmax(drilling > period.grid_power_W * (1 + LIMIT_TOL)))
        raise ShiftInfeasibleError(period.name, t0_s + edges[k], "charger",
                                   f"the drilling load {drilling[k] / 1e3:.1f} kW exceeds the grid supply "
                                   f"{period.grid_power_W / 1e3:.1f} kW through the cable")
    for k in range(n):
        dt = edges[k + 1] - edges[k]
        try:
            step = _step(m, period, soc, t_b, drilling[k], charge_cmd_W, dt, resistance)
        except BatteryLimitError as exc:
            raise ShiftInfeasibleError(period.name, t0_s + edges[k], "battery power", str(exc)) from None
        cyc, cal = mach.ageing_increments(m, step["battery_current_A"], dt, t_b, soc)
        for key in ROW_KEYS:
            rows[key].append(step.get(key))
        rows["time_s"][-1] = t0_s + edges[k]
        rows["dt_s"][-1] = dt
        rows["soc_pct"][-1], rows["battery_C"][-1], rows["motor_C"][-1] = soc, t_b, t_m
        soc = soc - 100.0 * step["battery_current_A"] * dt / (S_PER_H * b.capacity_Ah)
        t_b = mach.battery_step_C(m, t_b, step["heat_W"], dt)
        t_m = mach.motor_step_C(m, t_m, 0.0, dt)
        checks["cycle_virtual"] = checks["cycle_virtual"] + cyc
        checks["calendar_virtual"] = checks["calendar_virtual"] + cal
        _update_checks(m, period, checks, soc, t_b, t0_s + edges[k + 1], strict)
    return rows, State(soc, t_b, t_m), checks


#: Row keys of a stepped period (the ledger and the signals).
ROW_KEYS = ("time_s", "dt_s", "soc_pct", "battery_C", "motor_C", *SOURCES, *USES, "battery_current_A",
            "battery_terminal_W", "charge_W", "heat_removed_W", "speed_mps")


def per_state_resistance_ohm(battery, soc_pct, temperature_C):
    """:func:`rigenergy.components.battery.resistance_ohm` of every state of a batch on its own (one
    temperature each: the table collapsed at it, as a single state gets it), so that a batch of
    shifts gives every shift the numbers it gets alone."""
    if np.ndim(temperature_C) == 0:
        return bat.resistance_ohm(battery, soc_pct, temperature_C)
    return bat.resistance_each_ohm(battery, soc_pct, temperature_C)


def _step(m: mach.Machine, period: Period, soc, t_b, drilling_W, charge_cmd_W, dt_s,
          resistance=bat.resistance_ohm) -> dict:
    """Powers of one step from its start state (see the module text); arrays broadcast."""
    st = m.settings
    v = m.vehicle
    b = v.battery
    ocv = bat.ocv_V(b, soc)
    r = resistance(b, soc, t_b)
    q_removed, cooling = mach.cooling_W(m, t_b)
    aux = np.broadcast_to(np.asarray(v.aux_power_W, dtype=float), np.shape(soc))
    bus = auxiliary_battery_power_W(aux + cooling, v.dcdc_efficiency)
    zero = np.zeros(np.shape(soc))
    if period.connected:
        eff = period.charger_efficiency
        cd = st.thermal.charge_derating
        derate = thermal.window_factor(t_b, cd.low_zero_C, cd.low_full_C, cd.high_full_C, cd.high_zero_C)
        accept = chg.cccv_power_W(b, ocv, r, derate)
        # no further than the charge target within this step: the current that lands exactly on it
        target = st.soc_max_pct if period.charge_to_soc_pct is None else min(st.soc_max_pct, period.charge_to_soc_pct)
        i_to_max = np.minimum((soc - target) * S_PER_H * b.capacity_Ah / (100.0 * dt_s), 0.0)
        accept = np.minimum(accept, -bat.power_at_current_W(ocv, r, i_to_max))
        want = np.minimum(np.maximum(accept, 0.0), charge_cmd_W)
        out = np.minimum(chg.charger_output_W(period.grid_power_W, drilling_W, period.charger_limit_W, eff), bus + want)
        grid = chg.grid_power_W(drilling_W, out, eff)
        charger_loss = out / eff - out
    else:
        out, grid, charger_loss = zero, zero, zero
        drilling_W = 0.0
    terminal = bus - out
    current = bat.current_from_power_A(terminal, ocv, r, where=f" in period '{period.name}'")
    i2r = current * current * r
    return {"grid_W": grid + zero, "battery_W": ocv * current, "wheels_W": zero,
            "losses_W": i2r + charger_loss + (bus - aux - cooling), "drilling_W": drilling_W + zero,
            "auxiliary_W": aux + zero, "cooling_W": cooling + zero, "battery_current_A": current,
            "battery_terminal_W": terminal, "charge_W": np.maximum(-terminal, 0.0),
            "heat_removed_W": q_removed + zero, "speed_mps": zero,
            "heat_W": mach.heat_W(m, current, r, t_b)}


def _update_checks(m: mach.Machine, period: Period, checks: dict, soc, t_b, time_s: float, strict: bool) -> None:
    st = m.settings
    low = soc < st.soc_min_pct * (1 - LIMIT_TOL)
    hot = t_b > st.thermal.battery.max_temperature_C * (1 + LIMIT_TOL)
    if strict and np.any(low):
        raise ShiftInfeasibleError(period.name, time_s, "SOC window",
                                   f"SOC falls to {float(np.min(soc)):.2f} %, below soc_min_pct {st.soc_min_pct:g} %")
    if strict and np.any(hot):
        _check_battery_temperature(m, period, [time_s], [float(np.max(t_b))])
    checks["soc_ok"] &= ~low
    checks["temperature_ok"] &= ~hot
    checks["peak_battery_C"] = np.maximum(checks["peak_battery_C"], t_b)
    checks["min_soc_pct"] = np.minimum(checks["min_soc_pct"], soc)


# ============================================================================ the shift

def simulate_shift(m: mach.Machine, shift: Shift, charge_cmd_W: dict | None = None, strict: bool = True) -> ShiftResult:
    """Every period of ``shift`` in order. ``charge_cmd_W`` maps a connected period's name to the
    terminal charging power asked of the charger (missing: full power)."""
    charge_cmd_W = charge_cmd_W or {}
    state = State(shift.initial_soc_pct, shift.initial_battery_C, shift.initial_motor_C)
    t = 0.0
    parts, periods = [], []
    for i, p in enumerate(shift.periods):
        start = state
        if p.kind == "tram":
            rows, state = tram(m, p, state, t, strict)
            part = _tram_part(m, rows, state)
        else:
            part = _stepped_part(*stepped_period(m, p, state, t, charge_cmd_W.get(p.name, np.inf), strict))
            state = part[1]
        _add_period(parts, periods, i, p, start, part)
        t += p.duration_s
    return _result(m, shift, parts, periods, state)


def _tram_part(m: mach.Machine, rows: dict, end: State) -> tuple:
    """(rows, end state, peak pack temperature, cycle and calendar virtual ageing) of a tram leg."""
    cyc, cal = mach.ageing_increments(m, rows["battery_current_A"], rows["dt_s"], rows["battery_C"], rows["soc_pct"])
    return rows, end, float(max(np.max(rows["battery_C"]), end.battery_C)), float(np.sum(cyc)), float(np.sum(cal))


def _stepped_part(rows: dict, end: State, checks: dict) -> tuple:
    """The same as :func:`_tram_part` for a stepped period (one state)."""
    rows = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    end = State(float(end.soc_pct), float(end.battery_C), float(end.motor_C))
    return (rows, end, float(checks["peak_battery_C"]), float(checks["cycle_virtual"]),
            float(checks["calendar_virtual"]))


def _add_period(parts: list, periods: list, i: int, p: Period, start: State, part: tuple) -> None:
    rows, end, peak, v_cyc, v_cal = part
    frame = pd.DataFrame(rows)
    frame.insert(0, "period", i)
    parts.append(frame)
    periods.append(_period_summary(p, frame, start, end, peak, v_cyc, v_cal))


def _result(m: mach.Machine, shift: Shift, parts: list, periods: list, state: State) -> ShiftResult:
    frame = pd.concat(parts, ignore_index=True)
    result = ShiftResult(frame, periods)
    result.ledger = shift_ledger(frame)
    result.ageing = ageing_summary(m, sum(p["ageing_cycle_virtual"] for p in periods),
                                   sum(p["ageing_calendar_virtual"] for p in periods))
    result.summary = _summary(m, shift, result, state)
    return result


def _period_summary(p: Period, frame: pd.DataFrame, start: State, end: State, peak_C, v_cyc, v_cal) -> dict:
    dt = frame["dt_s"].to_numpy()
    energy = {k.replace("_W", "_kWh"): float(np.sum(frame[k].to_numpy() * dt) / J_PER_KWH) for k in SOURCES + USES}
    return {"name": p.name, "kind": p.kind, "start_s": float(frame["time_s"].iloc[0]),
            "end_s": float(frame["time_s"].iloc[-1] + dt[-1]), "soc_start_pct": float(start.soc_pct),
            "soc_end_pct": float(end.soc_pct), "soc_min_pct": float(min(frame["soc_pct"].min(), end.soc_pct)),
            "battery_start_C": float(start.battery_C), "battery_end_C": float(end.battery_C),
            "battery_peak_C": peak_C, "motor_peak_C": float(max(frame["motor_C"].max(), end.motor_C)),
            "energy": energy, "ageing_cycle_virtual": v_cyc, "ageing_calendar_virtual": v_cal}


def shift_ledger(frame: pd.DataFrame) -> dict:
    """Both sides of grid + battery = wheels + losses + drilling + auxiliaries + cooling (kWh)."""
    dt = frame["dt_s"].to_numpy()
    kwh = {k.replace("_W", ""): float(np.sum(frame[k].to_numpy() * dt) / J_PER_KWH) for k in SOURCES + USES}
    lhs = kwh["grid"] + kwh["battery"]
    rhs = kwh["wheels"] + kwh["losses"] + kwh["drilling"] + kwh["auxiliary"] + kwh["cooling"]
    scale = max(abs(kwh["grid"]) + abs(kwh["battery"]), 1e-300)
    return {"terms_kWh": kwh, "sources_kWh": lhs, "uses_kWh": rhs, "residual_kWh": lhs - rhs,
            "residual_relative": (lhs - rhs) / scale}


def ageing_summary(m: mach.Machine, v_cycle: float, v_calendar: float) -> dict:
    """Fade of one shift (cycle and calendar terms) and the years to end of life with the shift
    repeated (:func:`rigenergy.components.ageing.repetitions_to_fade`)."""
    ag = m.settings.ageing
    n = ageing.repetitions_to_fade(v_cycle, ag.exponent, v_calendar, ag.calendar_exponent, ag.end_of_life_fade_pct)
    return {"cycle_virtual": v_cycle, "calendar_virtual": v_calendar,
            "first_shift_cycle_fade_pct": float(ageing.fade_pct(v_cycle, ag.exponent)),
            "first_shift_calendar_fade_pct": float(ageing.fade_pct(v_calendar, ag.calendar_exponent)),
            "shifts_to_end_of_life": n, "years_to_end_of_life": n / ag.shifts_per_year,
            "cycle_only_shifts_to_end_of_life": (m.cycle_eol_virtual / v_cycle) if v_cycle > 0 else float("inf"),
            "calendar_only_shifts_to_end_of_life": (m.calendar_eol_virtual / v_calendar) if v_calendar > 0
            else float("inf"),
            "end_of_life_fade_pct": ag.end_of_life_fade_pct, "shifts_per_year": ag.shifts_per_year}


def _summary(m: mach.Machine, shift: Shift, result: ShiftResult, end: State) -> dict:
    f = result.frame
    return {"shift": shift.name, "vehicle": m.vehicle.name, "duration_s": shift.duration_s,
            "pack_energy_kWh": m.pack_energy_kWh, "soc_start_pct": shift.initial_soc_pct,
            "soc_end_pct": float(end.soc_pct), "soc_min_pct": float(min(f["soc_pct"].min(), end.soc_pct)),
            "battery_peak_C": float(max(p["battery_peak_C"] for p in result.periods)),
            "motor_peak_C": float(max(p["motor_peak_C"] for p in result.periods)),
            "grid_kWh": result.ledger["terms_kWh"]["grid"], "chiller_cop": m.cop,
            "end_soc_met": bool(end.soc_pct >= shift.end_soc_min_pct - 1e-6)}
