"""Signal models of the discrepancy workflow: one cleaned log replayed through models driven by
*measured* inputs, one model per measured signal, and the residuals (docs/discrepancy.md).

- ``voltage``: pack terminal voltage from the measured current and temperature (OCV-R with the
  candidate's battery: capacity, resistance factors, RC pair, hysteresis);
- ``soc``: the BMS's SOC, emulated as the rig's BMS works (coulomb counting of its own current
  measurement with the nominal capacity, re-anchored towards the true SOC -- the model's
  coulomb count with the candidate's capacity -- after 20 s at a standstill; the anchoring
  error is a per-log nuisance fitted by least squares);
- ``current``: pack current from the measured motor torque and speed (motor loss map, inverter,
  auxiliaries through the DC-DC) at the measured voltage;
- ``torque``: motor torque predicted by the quasi-static model (:func:`rigenergy.simulation.qss.simulate_qss`,
  all candidate values in one batched call) from the smoothed measured speed and the logged
  grade, on the samples where the lockup clutch is closed;
- ``motor_speed``: the pump (motor) speed simulated on the open-clutch intervals
  (:class:`rigenergy.study.estimation.transmission.TransmissionProblem`) from the measured torque and turbine speed.

The noise level of each signal comes from the data (:func:`noise_rms`: robust first differences of
its residual, with a floor per signal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.signal import lfilter

from rigenergy.components import battery as bat
from rigenergy.components.motor import EfficiencyMap
from rigenergy.components.power_electronics import dc_power_W
from rigenergy.parameters.effects import HYSTERESIS_RATE_PER_AH, LOW_SOC_KNEE_PCT, RC_TAU_S, TEMPERATURE_REFERENCE_C
from rigenergy.parameters.vehicle import Vehicle
from rigenergy.simulation.cycle import Cycle
from rigenergy.study.discrepancy.chain import SOC0_WINDOW_S, bms_model, ocv_slope_V_per_pct, profile_offset
from rigenergy.study.discrepancy.drive_signals import (TORQUE_MIN_SPEED_MPS, lockup_speed_signal, speed_signal,
                                                       torque_signal)
from rigenergy.study.discrepancy.settings import RC_TAU_KEY, Settings
from rigenergy.study.estimation.transmission import transmission_data
from rigenergy.study.ingest.kind import log_source
from rigenergy.units import KMH_PER_MPS, S_PER_H

SIGNALS = ("voltage", "soc", "current", "torque", "motor_speed", "lockup_speed")
UNITS = {"voltage": "V", "soc": "%-points", "current": "A", "torque": "N*m", "motor_speed": "rad/s",
         "lockup_speed": "rad/s"}
LABELS = {"voltage": "battery voltage", "soc": "BMS SOC", "current": "battery current", "torque": "motor torque",
          "motor_speed": "motor speed (open clutch)", "lockup_speed": "motor speed (closed clutch)"}

BMS_REST_S = 20.0      # the BMS re-estimates its SOC from the OCV after this long at a standstill
BMS_REST_TAU_S = 15.0  # ... pulling its SOC towards that estimate with this time constant
STANDSTILL_MPS = 0.03
STEADY_ACCEL_MPS2 = 0.05


# ----------------------------------------------------------------------------- log inputs

def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples, the ends padded with the end values."""
    if n <= 1:
        return x.copy()
    k = np.ones(n) / n
    pad = n // 2
    xp = np.concatenate([np.full(pad, x[0]), x, np.full(n - 1 - pad, x[-1])])
    return np.convolve(xp, k, mode="valid")


@numba.njit(cache=True)
def _bms_emulate(target, step, gain, reset, reset_value, out):
    """BMS SOC for every row of ``target`` (B, T): count ``step``, pull towards target by ``gain``."""
    nb, nt = target.shape
    for b in range(nb):
        soc = reset_value[0]
        for k in range(nt):
            if reset[k]:
                soc = reset_value[k]
            out[b, k] = soc
            soc = soc + step[k] + gain[k] * (target[b, k] - soc)


@numba.njit(cache=True)
def _hysteresis_state(current, dt, rate_per_As, reset, out):
    """One-state hysteresis (the rig's): towards -1 while discharging, +1 while charging."""
    nb, nt = current.shape
    for b in range(nb):
        h = 0.0
        for k in range(nt):
            if reset[k]:
                h = 0.0
            out[b, k] = h
            c = current[b, k]
            if c != 0.0:
                target = -1.0 if c > 0.0 else 1.0
                h += min(rate_per_As * abs(c) * dt[k], 1.0) * (target - h)


@dataclass
class LogInputs:
    """One cleaned log, prepared for the signal models."""

    log_id: str
    vehicle: Vehicle
    t: np.ndarray
    dt: np.ndarray
    seg: np.ndarray
    reset: np.ndarray          # first sample of the log
    seg_start: np.ndarray      # first sample of every segment
    gap_charge: np.ndarray     # charge (A s) the BMS counted across the gap after a segment's last sample
    current: np.ndarray
    voltage: np.ndarray
    temp: np.ndarray
    soc_bms: np.ndarray
    speed: np.ndarray          # smoothed, m/s
    grade: np.ndarray          # logged, rise/run
    lock: np.ndarray
    motor_w: np.ndarray
    motor_t: np.ndarray
    still: np.ndarray
    blocks: np.ndarray
    masks: dict
    bms_step: np.ndarray
    bms_gain: np.ndarray
    bms_basis: np.ndarray      # response of the emulated BMS to a unit anchoring error
    cycle: Cycle
    tq_measured: np.ndarray    # interval means of the measured torque (QSS intervals)
    tq_mask: np.ndarray
    trans: object = None       # TransmissionData of the open-clutch intervals (or None)
    soc_pct_for_regions: np.ndarray | None = None
    source: dict | None = None  # the log's kind (rigenergy.study.ingest.kind.log_source)
    bms: dict | None = None     # the BMS model chosen for this log (chain.bms_model)
    voltage_noise_V: float = 0.3  # the voltage's noise, for the prior of the initial-SOC offset
    w_measured: np.ndarray | None = None  # measured motor speed at the start of every interval (rad/s)
    speed_raw: np.ndarray | None = None   # vehicle speed (m/s) as measured, not smoothed


def _fill(x: np.ndarray) -> np.ndarray:
    """Finite values, gaps filled by the previous (or next) valid sample."""
    x = np.asarray(x, dtype=float).copy()
    ok = np.isfinite(x)
    if ok.all():
        return x
    if not ok.any():
        return np.zeros_like(x)
    idx = np.where(ok, np.arange(len(x)), 0)
    np.maximum.accumulate(idx, out=idx)
    x = x[idx]
    first = int(np.flatnonzero(ok)[0])
    x[:first] = x[first]
    return x


#: Columns of the cleaned log the signal models read (NaN where a log lacks one).
COLUMNS = ("battery_current_A", "battery_voltage_V", "battery_temp_C", "battery_soc_pct", "vehicle_speed_kmh",
           "wheel_speed_rpm", "grade_pct", "lockup_clutch", "motor_speed_rpm", "motor_torque_Nm")


def _gap_charge(table, seg_start: np.ndarray, vehicle: Vehicle) -> np.ndarray:
    """Charge (A s) the BMS counted across each logging gap (at a segment's last sample; NaN elsewhere)."""
    gap_charge = np.full(len(seg_start), np.nan)
    q_nom_As = S_PER_H * float(vehicle.battery.capacity_Ah)
    for k in np.flatnonzero(seg_start[1:]):
        a, b_ = table["battery_soc_pct"].iloc[k], table["battery_soc_pct"].iloc[k + 1]
        if np.isfinite(a) and np.isfinite(b_):
            gap_charge[k] = -(float(b_) - float(a)) / 100.0 * q_nom_As
    return gap_charge


def _speed_mps(raw: dict, vehicle: Vehicle, smooth_samples: int) -> np.ndarray:
    """Vehicle speed (m/s, >= 0): the logged speed, averaged with the wheel speed where both are
    logged, smoothed by a moving average over ``smooth_samples``."""
    v_kmh = raw["vehicle_speed_kmh"]
    if np.isfinite(raw["wheel_speed_rpm"]).any():
        # (rpm * pi) / 30 here and for the motor speed below, not rpm * RPM_TO_RADPS (a last bit
        # apart): the last bits decide the order of the candidates tied at zero gain in
        # findings.json (measured: with RPM_TO_RADPS for the wheel speed the written findings change)
        v_wheel = raw["wheel_speed_rpm"] * np.pi / 30.0 * float(vehicle.wheel_radius_m) * KMH_PER_MPS
        v_kmh = np.where(np.isfinite(v_kmh) & np.isfinite(v_wheel), 0.5 * (v_kmh + v_wheel),
                         np.where(np.isfinite(v_kmh), v_kmh, v_wheel))
    return np.maximum(_moving_average(_fill(v_kmh) / KMH_PER_MPS, smooth_samples), 0.0)


def _bms_inputs(t, dt, reset, seg_start, still, gap_charge, cur, vehicle: Vehicle):
    """Inputs of the BMS emulation: its own count with the nominal capacity (``step``), the pull
    towards the true SOC after a rest (``gain``) and the response to a unit anchoring error (``basis``)."""
    n = len(t)
    run = np.zeros(n)
    for k in range(1, n):
        run[k] = run[k - 1] + (t[k] - t[k - 1]) if (still[k] and not reset[k]) else 0.0
    step_dt = np.diff(t, append=t[-1])
    gain = np.where(run >= BMS_REST_S, 1.0 - np.exp(-step_dt / BMS_REST_TAU_S), 0.0)
    q_nom = float(vehicle.battery.capacity_Ah)
    bms_step = -100.0 * np.where(np.isfinite(gap_charge), gap_charge, cur * dt) / (S_PER_H * q_nom)
    basis = np.empty((1, n))
    _bms_emulate(np.ones((1, n)), np.zeros(n), gain, seg_start, np.zeros(n), basis)
    return bms_step, gain, basis[0]


def _torque_mask(t, seg, lock, speed, torque_raw, smooth_samples: int) -> np.ndarray:
    """The intervals the quasi-static torque is compared on: clutch closed (as logged) at and above
    :data:`~rigenergy.study.discrepancy.drive_signals.TORQUE_MIN_SPEED_MPS`, within one segment,
    measured torque at both ends, and steady driving. Not above the model's engage speed: where the
    machine keeps the clutch closed below it (a lockup released by turbine speed, or the hysteresis
    of a speed threshold) the slow closed-clutch intervals are the torque's lowest speeds -- what
    separates a loss that grows with speed from a constant force (docs/discrepancy.md, "Twins")."""
    lock_iv = (lock[:-1] > 0.5) & (lock[1:] > 0.5)
    v_iv = 0.5 * (speed[1:] + speed[:-1])
    ok_t = np.isfinite(torque_raw[:-1]) & np.isfinite(torque_raw[1:])
    tq_mask = lock_iv & (v_iv >= TORQUE_MIN_SPEED_MPS) & (seg[1:] == seg[:-1]) & ok_t
    tq_mask &= np.diff(t) < 0.15
    # steady driving only: transients (launches, lock-ups, the driver's corrections) are where a
    # quasi-static model of a dynamic drive differs most, and every candidate acts in steady state
    acc = np.abs(np.diff(speed) / np.maximum(np.diff(t), 1e-3))
    win = 2 * smooth_samples + 1
    acc_max = np.array([0.0]) if len(acc) == 0 else \
        np.lib.stride_tricks.sliding_window_view(np.pad(acc, win // 2, mode="edge"), win).max(axis=1)
    tq_mask &= acc_max < STEADY_ACCEL_MPS2
    return tq_mask


def _open_clutch(table, vehicle: Vehicle, log_id: str):
    """TransmissionData of the log's open-clutch intervals, or None (no converter, none found)."""
    if vehicle.driveline.torque_converter is None:
        return None
    try:
        td = transmission_data(table, vehicle, log_id, min_samples=5)
    except Exception:  # noqa: BLE001 - a log without the needed columns has no open-clutch signal
        return None
    return td if td.n_samples > 0 else None


#: The signals a bench log carries: its current is the cycler's input, the drive is idle.
BENCH_SIGNALS = ("voltage", "soc")


def prepare_log(table, vehicle: Vehicle, log_id: str, settings: Settings = Settings(),
                source: str | None = None) -> LogInputs:
    """Signals and masks of one cleaned log (:func:`rigenergy.study.ingest.clean.clean_log` table).
    ``source``: the manifest's ``vehicle`` or ``bench`` (None: detected, :func:`log_source`); a bench
    log keeps only the :data:`BENCH_SIGNALS` (its current is an input, not a prediction)."""
    t = table["time_s"].to_numpy(float)
    n = len(t)
    seg = table["segment"].to_numpy() if "segment" in table else np.zeros(n, dtype=int)
    # one count over the whole log: across a logging gap the current is held (the charge of a few
    # seconds; restarting from the BMS instead would import the BMS's drift into the model)
    reset = np.zeros(n, dtype=bool)
    reset[0] = True
    dt = np.diff(t, append=t[-1])
    # across a logging gap (a new segment) the charge is what the BMS counted meanwhile
    seg_start = np.ones(n, dtype=bool)
    seg_start[1:] = seg[1:] != seg[:-1]
    gap_charge = _gap_charge(table, seg_start, vehicle)
    raw = {c: table[c].to_numpy(float) if c in table else np.full(n, np.nan) for c in COLUMNS}
    ok_bat = np.isfinite(raw["battery_current_A"]) & np.isfinite(raw["battery_voltage_V"]) & np.isfinite(raw["battery_temp_C"])
    cur = _fill(raw["battery_current_A"])
    volt = _fill(raw["battery_voltage_V"])
    temp = _fill(raw["battery_temp_C"])
    soc_bms = _fill(raw["battery_soc_pct"])
    speed = _speed_mps(raw, vehicle, settings.smooth_samples)
    grade = _fill(np.nan_to_num(raw["grade_pct"], nan=0.0)) / 100.0
    lock = _fill(raw["lockup_clutch"])
    motor_w = _fill(raw["motor_speed_rpm"]) * np.pi / 30.0  # (rpm * pi) / 30: see the wheel speed
    motor_t = _fill(raw["motor_torque_Nm"])
    still = speed < STANDSTILL_MPS
    bms_step, gain, basis = _bms_inputs(t, dt, reset, seg_start, still, gap_charge, cur, vehicle)
    bms = bms_model(t, raw["battery_soc_pct"], raw["battery_current_A"], still, seg_start,
                    float(vehicle.battery.capacity_Ah))
    v_noise = noise_rms(volt, settings.noise_floor.get("voltage", 0.1))
    # blocks: contiguous in time
    blocks = np.minimum((np.arange(n) * settings.n_blocks) // max(n, 1), settings.n_blocks - 1)
    # quasi-static torque on closed-clutch intervals
    cyc = Cycle(log_id, t, speed, grade)
    tq_mask = _torque_mask(t, seg, lock, speed, raw["motor_torque_Nm"], settings.smooth_samples)
    tq_measured = 0.5 * (motor_t[1:] + motor_t[:-1])
    masks = {"voltage": ok_bat & np.isfinite(raw["battery_soc_pct"]), "soc": np.isfinite(raw["battery_soc_pct"]),
             "current": ok_bat & np.isfinite(raw["motor_torque_Nm"]) & np.isfinite(raw["motor_speed_rpm"]),
             "torque": tq_mask, "lockup_speed": tq_mask & np.isfinite(raw["motor_speed_rpm"][:-1])
             & np.isfinite(raw["motor_speed_rpm"][1:])}
    trans = _open_clutch(table, vehicle, log_id)
    if trans is not None:
        masks["motor_speed"] = trans.mask
    kind = log_source(table, vehicle, source)
    if kind["kind"] == "bench":
        masks = {k: m for k, m in masks.items() if k in BENCH_SIGNALS}
        trans = None
    for k in [k for k, m in masks.items() if not np.any(m)]:
        del masks[k]  # a signal without a usable sample in this log is not modelled
    return LogInputs(log_id, vehicle, t, dt, seg, reset, seg_start, gap_charge, cur, volt, temp, soc_bms, speed, grade, lock, motor_w,
                     motor_t, still, blocks, masks, bms_step, gain, basis, cyc, tq_measured, tq_mask, trans, source=kind,
                     bms=bms, voltage_noise_V=v_noise, w_measured=motor_w[:-1],
                     speed_raw=_speed_mps(raw, vehicle, 1))


# ----------------------------------------------------------------------------- signal models

def _col(values: dict, eid: str, nb: int) -> np.ndarray:
    """Effect magnitude as a (B, 1) column (0 when absent)."""
    return np.broadcast_to(np.asarray(values.get(eid, 0.0), dtype=float).reshape(-1, 1), (nb, 1))


def _soc_tables(log: LogInputs, soc: np.ndarray) -> tuple:
    """(pack resistance at the log's temperatures, OCV, OCV slope per %-point) at the SOCs ``soc``
    (clipped to 0..100). The search evaluates many candidates whose effects leave the SOC as it is, so
    the last few results are kept on the log (matched by the SOC values; read-only arrays)."""
    b = log.vehicle.battery
    memo = log.__dict__.setdefault("_soc_tables_memo", [])
    for key_b, key_t, key_soc, out in memo:
        if key_b is b and key_t is log.temp and key_soc.shape == soc.shape and np.array_equal(key_soc, soc):
            return out
    out = (bat.resistance_ohm(b, soc, np.broadcast_to(log.temp, soc.shape)), bat.ocv_V(b, soc),
           ocv_slope_V_per_pct(b, soc))
    for a in out:
        a.setflags(write=False)
    memo.insert(0, (b, log.temp, soc.copy(), out))
    del memo[4:]
    return out


def _battery_signals(log: LogInputs, values: dict, nb: int) -> dict:
    """Terminal voltage, the emulated BMS SOC and the model SOC (each (B, T)) with the battery effects."""
    b = log.vehicle.battery
    n = len(log.t)
    offset = _col(values, "current_sensor_offset", nb)
    i_true = log.current[None, :] - offset                      # (B, T)
    fade = _col(values, "capacity_fade", nb)
    ns = 1 if (np.all(offset == offset[0]) and np.all(fade == fade[0])) else nb  # rows the SOC differs in
    if ns == 1:
        offset, fade, i_true = offset[:1], fade[:1], i_true[:1]
    q = b.capacity_Ah * (1.0 - fade)
    # model SOC: coulomb count of the true current from the BMS value at each segment's start
    charge = i_true * log.dt[None, :]
    gap = np.isfinite(log.gap_charge)
    if gap.any():
        charge[:, gap] = log.gap_charge[gap]
    csum = np.concatenate([np.zeros((ns, 1)), np.cumsum(charge[:, :-1], axis=1)], axis=1)
    starts = np.maximum.accumulate(np.where(log.reset, np.arange(n), 0))
    soc = log.soc_bms[starts][None, :] - 100.0 * (csum - csum[:, starts]) / (S_PER_H * q)
    r0, e, slope = _soc_tables(log, np.clip(soc, 0.0, 100.0))
    r0 = r0 * (1.0 + _col(values, "resistance_growth", nb))
    g_low = _col(values, "resistance_low_soc", nb)
    if np.any(g_low):
        r0 = r0 * bat.low_soc_resistance_factor(soc, g_low, LOW_SOC_KNEE_PCT)
    g_t = _col(values, "resistance_temperature", nb)
    if np.any(g_t):
        r0 = r0 * bat.temperature_resistance_factor(log.temp[None, :], g_t, TEMPERATURE_REFERENCE_C)
    h_v = _col(values, "ocv_hysteresis", nb)
    if np.any(h_v):
        h = np.empty((nb, n))
        _hysteresis_state(np.ascontiguousarray(np.broadcast_to(i_true, (nb, n))), log.dt,
                          HYSTERESIS_RATE_PER_AH / S_PER_H, log.reset, h)
        e = e + h_v * float(b.cells_in_series) * h
    rc = _col(values, "rc_polarisation", nb)
    if np.any(rc):
        e = e - rc * _rc_voltage(log, r0 * i_true, values.get(RC_TAU_KEY, RC_TAU_S), nb)
    u = e - r0 * i_true
    gain = _col(values, "voltage_sensor_gain", nb)
    if np.any(gain):  # the logger's voltage: true (1 + m)
        u = u * (1.0 + gain)
    # the BMS: its own count (of the measured current, nominal capacity), anchored to the model SOC
    target = np.ascontiguousarray(soc)
    out = np.empty((ns, n))
    _bms_emulate(target, log.bms_step, log.bms_gain, log.seg_start, log.soc_bms, out)
    # the other documented BMS: pure coulomb counting (no pull; independent of the model's SOC)
    out_c = np.empty((1, n))
    _bms_emulate(target[:1], log.bms_step, np.zeros(n), log.seg_start, log.soc_bms, out_c)
    if np.any(gain):
        slope = slope * (1.0 + gain)
    return {"soc_coulomb": np.broadcast_to(out_c, (nb, n)),"voltage": np.broadcast_to(u, (nb, n)), "soc": np.broadcast_to(out, (nb, n)),
            "soc_model": np.broadcast_to(soc, (nb, n)),
            "voltage_slope": np.broadcast_to(slope, (nb, n))}


def _rc_voltage(log: LogInputs, x: np.ndarray, tau_s, nb: int) -> np.ndarray:
    """Voltage (B, T) of one RC pair driven by ``x`` = R0 i (rows 1 or B) with time constant(s)
    ``tau_s`` (scalar or (B,)): one first-order filter per distinct time constant."""
    d0 = float(np.median(log.dt[log.dt > 0])) if np.any(log.dt > 0) else None
    tau = np.broadcast_to(np.asarray(tau_s, float).ravel(), (nb,))
    taus = np.unique(tau)
    if len(taus) == 1:
        d = np.exp(-d0 / float(taus[0])) if d0 else 1.0
        return lfilter([0.0, 1.0 - d], [1.0, -d], x, axis=1)
    out = np.empty((nb, x.shape[1]))
    for tk in taus:
        rows = tau == tk
        d = np.exp(-d0 / float(tk)) if d0 else 1.0
        out[rows] = lfilter([0.0, 1.0 - d], [1.0, -d], x[rows] if x.shape[0] == nb else x[:1], axis=1)
    return out


def _current_signal(log: LogInputs, values: dict, nb: int) -> np.ndarray:
    """Pack current (B, T) from the measured motor torque and speed at the measured voltage."""
    v = log.vehicle
    emap = EfficiencyMap.from_motor(v.motor)
    p_dc = dc_power_W(emap.electrical_power_W(log.motor_t, log.motor_w), v.inverter_efficiency)
    p_dc = np.where(log.motor_w > 0.5, p_dc, np.where(np.abs(log.motor_t) > 1.0, p_dc, 0.0))
    aux = (float(v.aux_power_W) + _col(values, "auxiliary_load", nb)) / float(v.dcdc_efficiency)
    gain = _col(values, "voltage_sensor_gain", nb)
    if np.any(gain):  # the true voltage is the logged one / (1 + m)
        return (p_dc[None, :] + aux) * (1.0 + gain) / log.voltage[None, :] + _col(values, "current_sensor_offset", nb)
    return (p_dc[None, :] + aux) / log.voltage[None, :] + _col(values, "current_sensor_offset", nb)


def predict(log: LogInputs, values: dict, signals=SIGNALS) -> dict:
    """Model predictions (B, T) of the measured signals with effect magnitudes ``values``
    (id -> scalar or (B,) array; also the candidates' second parameters under their keys, e.g.
    ``settings.RC_TAU_KEY``). Only the requested signals are computed."""
    sizes = [np.size(x) for x in values.values()] or [1]
    nb = max(sizes)
    out = {}
    # only the signals this log carries (a bench log: voltage and SOC; no open-clutch interval: no speed)
    signals = [s for s in signals if s in log.masks or (s == "voltage" and "soc" in log.masks)
               or (s == "soc" and "voltage" in log.masks)]
    if "voltage" in signals or "soc" in signals:
        s = _battery_signals(log, values, nb)
        out["voltage"], out["soc"] = s["voltage"], s["soc"]
        out["soc_model"] = s["soc_model"]
        out["voltage_slope"] = s["voltage_slope"]
        out["soc_coulomb"] = s["soc_coulomb"]
    if "current" in signals:
        out["current"] = _current_signal(log, values, nb)
    if "torque" in signals:
        out["torque"] = torque_signal(log, values, nb)
    if "lockup_speed" in signals:
        out["lockup_speed"] = lockup_speed_signal(log, values, nb)
    if "motor_speed" in signals and log.trans is not None:
        out["motor_speed"] = speed_signal(log, values, nb)
    return out


def residuals(log: LogInputs, pred: dict) -> dict:
    """Measured minus modelled, (B, n_mask) per signal, with the BMS anchoring error profiled out."""
    res = {}
    pred = {k: v for k, v in pred.items() if k in log.masks or k in ("soc_model", "voltage_slope", "soc_coulomb")}
    if "voltage" in pred:
        m = log.masks["voltage"]
        r = log.voltage[m][None, :] - pred["voltage"][:, m]
        if "voltage_slope" in pred:  # the initial-SOC offset profiled out (chain.profile_offset)
            r = profile_offset(r, np.ascontiguousarray(pred["voltage_slope"][:, m]), log.voltage_noise_V,
                               soc0_window(log))[0]
        res["voltage"] = r
    if "soc" in pred:
        m = log.masks["soc"]
        r = log.soc_bms[m][None, :] - pred["soc"][:, m]
        basis = log.bms_basis[m]
        den = float(basis @ basis)
        if den > 1e-9:
            err = (r @ basis) / den
            r = r - err[:, None] * basis[None, :]
        if "soc_coulomb" in pred:  # the BMS model that fits this model's SOC better, per row (chain.py)
            rc = log.soc_bms[m][None, :] - pred["soc_coulomb"][:, m]
            rc = rc - rc.mean(axis=1, keepdims=True)  # its start value's rounding (0.1 %-point) stays: profiled out
            use_c = np.sum(rc * rc, axis=1) < np.sum(r * r, axis=1)
            r = np.where(use_c[:, None], rc, r)
        res["soc"] = r
    if "current" in pred:
        m = log.masks["current"]
        res["current"] = log.current[m][None, :] - pred["current"][:, m]
    if "torque" in pred:
        m = log.masks["torque"]
        res["torque"] = log.tq_measured[m][None, :] - pred["torque"][:, m]
    if "lockup_speed" in pred:
        m = log.masks["lockup_speed"]
        res["lockup_speed"] = log.w_measured[m][None, :] - pred["lockup_speed"][:, m]
    if "motor_speed" in pred and "motor_speed" in log.masks:
        m = log.masks["motor_speed"]
        res["motor_speed"] = log.trans.motor_radps[m][None, :] - pred["motor_speed"][:, m]
    return res


def soc0_window(log: LogInputs) -> np.ndarray:
    """The voltage samples the initial-SOC offset is fitted on: the log's first SOC0_WINDOW_S."""
    tv = log.t[log.masks["voltage"]]
    return tv <= (tv[0] if tv.size else 0.0) + SOC0_WINDOW_S


def block_index(log: LogInputs, signal: str) -> np.ndarray:
    """The cross-validation block of every residual sample of ``signal``."""
    if signal in ("torque", "lockup_speed"):
        return log.blocks[:-1][log.masks[signal]]
    return log.blocks[log.masks[signal]]


def noise_rms(r: np.ndarray, floor: float = 0.0) -> float:
    """White-noise level of a residual from its first differences (robust: MAD), with a floor."""
    r = np.asarray(r, float)
    if r.size < 10:
        return float(floor)
    d = np.diff(r)
    mad = 1.4826 * np.median(np.abs(d - np.median(d)))
    return float(max(mad / math.sqrt(2.0), floor))


def signal_stats(r: np.ndarray, sigma: float, floor: float = 0.0) -> dict:
    """RMS, noise, excess rms^2/noise^2 - 1 and the gap: the RMS above the noise and above the
    effect-free excess ``floor`` (noise * sqrt(max(excess - floor, 0)))."""
    rms = float(np.sqrt(np.mean(r * r))) if r.size else None
    excess = float(rms * rms / (sigma * sigma) - 1.0) if rms else 0.0
    return {"rms": rms, "noise_rms": sigma, "gap": sigma * math.sqrt(max(excess - floor, 0.0)), "excess": excess}
