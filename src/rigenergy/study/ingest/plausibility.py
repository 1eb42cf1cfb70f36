"""What values are plausible for their units and the vehicle (docs/ingest.md).

- :func:`outlier_rules`: per signal, the plausible range and the largest plausible change between
  two samples (the cleaning flags samples outside them as outliers).
- :func:`check_units`: errors with a hint for a column whose values are implausible for its unit
  (a cell voltage for the pack voltage, m/s for km/h, rad/s for rpm, a fraction for percent ...);
  the ratios it computes go into the quality record.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rigenergy.components.driveline import topology
from rigenergy.parameters.vehicle import Vehicle
from rigenergy.study.ingest.logfile import IngestError
from rigenergy.units import KMH, KMH_PER_MPS, RADPS_TO_RPM, RPM_TO_RADPS

#: Fewest samples a unit-plausibility ratio is computed from (fewer: the check is skipped).
MIN_UNIT_SAMPLES = 20
#: The unit checks use at most this many evenly spaced samples of a log.
UNIT_CHECK_SAMPLES = 500_000
#: A speed counts as motion for the unit checks only this many noise sd (:func:`noise_sd`) above zero.
NOISE_MULTIPLE = 5.0
#: Hints look for these factors within this relative tolerance.
HINT_TOL = 0.15


def outlier_rules(vehicle: Vehicle) -> dict[str, dict[str, float]]:
    """Per signal: plausible range [min, max] and the largest plausible change between two samples,
    max(max_rate_per_s x interval, min_jump) (None: no jump rule). Derived from the vehicle where
    it matters."""
    r = float(vehicle.wheel_radius_m)
    wheel_rpm_per_kmh = 1000.0 / 60.0 / (2.0 * math.pi * r)
    vmax = 1.5 * float(vehicle.max_speed_kmh)
    nmax = 1.2 * float(vehicle.motor.max_speed_rpm)
    tmax = 1.5 * float(vehicle.motor.max_torque_Nm)
    b = vehicle.battery
    ns, npar = float(b.cells_in_series), float(b.cells_in_parallel)
    accel_kmh_per_s = 3.0 * KMH_PER_MPS  # 3 m/s^2: beyond what a 20 t rig on tyres does
    return {
        "vehicle_speed_kmh": dict(min=-vmax, max=vmax, max_rate_per_s=accel_kmh_per_s, min_jump=1.0),
        "wheel_speed_rpm": dict(min=-vmax * wheel_rpm_per_kmh, max=vmax * wheel_rpm_per_kmh,
                                max_rate_per_s=accel_kmh_per_s * wheel_rpm_per_kmh, min_jump=wheel_rpm_per_kmh),
        "motor_speed_rpm": dict(min=-nmax, max=nmax, max_rate_per_s=10000.0, min_jump=50.0),
        "motor_torque_Nm": dict(min=-tmax, max=tmax, max_rate_per_s=20000.0, min_jump=50.0),
        "battery_voltage_V": dict(min=0.9 * ns * b.cell.min_voltage_V, max=1.1 * ns * b.cell.max_voltage_V,
                                  max_rate_per_s=1000.0, min_jump=30.0),
        "battery_current_A": dict(min=-2.0 * npar * b.cell.max_charge_current_A,
                                  max=2.0 * npar * b.cell.max_discharge_current_A, max_rate_per_s=20000.0,
                                  min_jump=100.0),
        "battery_soc_pct": dict(min=0.0, max=100.0, max_rate_per_s=1.0, min_jump=0.5),
        "battery_temp_C": dict(min=-40.0, max=80.0, max_rate_per_s=1.0, min_jump=1.0),
        "ambient_temp_C": dict(min=-50.0, max=60.0, max_rate_per_s=1.0, min_jump=2.0),
        # grade comes from a survey of the route, piecewise constant per stretch: steps are real
        "grade_pct": dict(min=-40.0, max=40.0, max_rate_per_s=None, min_jump=None),
    }


def _finite(x):
    x = np.asarray(x, dtype=float)
    return x[np.isfinite(x)]


def _near(value, factor, tol=HINT_TOL) -> bool:
    return value is not None and abs(value / factor - 1.0) <= tol


def noise_sd(x: np.ndarray) -> float:
    """Robust standard deviation of a signal's sample-to-sample noise: the MAD of its first
    differences / (0.6745 sqrt 2) (0 for a constant or too short signal)."""
    x = _finite(x)
    if len(x) < 3:
        return 0.0
    d = np.diff(x)
    return float(np.median(np.abs(d - np.median(d))) / (0.6745 * math.sqrt(2.0)))


def _abs_ratio(a, b, mask=None) -> tuple[float | None, int]:
    """Median of |a|/|b| over samples where both are well away from zero (scale-free selection:
    above a tenth of their 95th percentile and above :data:`NOISE_MULTIPLE` x their noise, so a
    log at a standstill with noisy speed sensors (a bench log) is skipped, not failed)."""
    noise_a, noise_b = noise_sd(a), noise_sd(b)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        a, b = np.abs(a), np.abs(b)
        ok = np.isfinite(a) & np.isfinite(b)
        if mask is not None:
            ok &= mask
        if np.count_nonzero(ok) < MIN_UNIT_SAMPLES:
            return None, int(np.count_nonzero(ok))
        pa_, pb = np.percentile(a[ok], 95), np.percentile(b[ok], 95)
        if not (pa_ > 0 and pb > 0 and np.isfinite(pa_) and np.isfinite(pb)):
            return None, 0
        ok &= (a > max(0.1 * pa_, NOISE_MULTIPLE * noise_a)) & (b > max(0.1 * pb, NOISE_MULTIPLE * noise_b))
        n = int(np.count_nonzero(ok))
        if n < MIN_UNIT_SAMPLES:
            return None, n
        ratio = float(np.median(a[ok] / b[ok]))
    return (ratio if math.isfinite(ratio) else None), n


def _speed_unit_hint(f: float, reference_col: str, otherwise: str) -> tuple[str, str]:
    """(hint, column) for a vehicle speed that is ``f`` times the speed from ``reference_col``."""
    if _near(f, KMH):
        return "vehicle_speed_kmh looks like m/s (multiply by 3.6)", "vehicle_speed_kmh"
    if _near(f, 1 / 1.609344):
        return "vehicle_speed_kmh looks like mph (multiply by 1.609)", "vehicle_speed_kmh"
    if _near(f, RADPS_TO_RPM):
        return f"{reference_col} looks like rad/s (multiply by 60/(2 pi) = 9.549)", reference_col
    return otherwise, "vehicle_speed_kmh"


def check_units(path: Path, cols: dict[str, np.ndarray], vehicle: Vehicle, tol: float) -> dict:
    """Errors with a hint for values implausible for their unit; the ratios go into the quality record."""
    checks: dict[str, dict] = {}
    n = len(cols["battery_voltage_V"])
    stride = max(1, -(-n // UNIT_CHECK_SAMPLES))
    full = cols
    cols = {c: x[::stride] for c, x in cols.items()}  # evenly spaced samples (views)
    b = vehicle.battery
    ns = int(b.cells_in_series)
    vmin, vmax = float(b.cell.min_voltage_V), float(b.cell.max_voltage_V)
    lo, hi = ns * vmin, ns * vmax
    med = float(np.median(_finite(cols["battery_voltage_V"])))
    checks["battery_voltage_V"] = {"median_V": med, "expected_V": [lo, hi], "check": "median within the pack's "
                                   "range (cells_in_series x cell min/max voltage)"}
    if not lo * (1 - tol) <= med <= hi * (1 + tol):
        if vmin * (1 - tol) <= med <= vmax * (1 + tol):
            hint = f"looks like a cell voltage; the column must hold the pack voltage ({ns} cells in series)"
        elif lo * (1 - tol) <= med / 1000 <= hi * (1 + tol):
            hint = "looks like millivolts (divide by 1000)"
        elif lo * (1 - tol) <= med * 1000 <= hi * (1 + tol):
            hint = "looks like kilovolts (multiply by 1000)"
        else:
            hint = f"check the unit and that the manifest names the right vehicle (it names '{vehicle.name}')"
        raise IngestError(path, f"pack voltage implausible for vehicle '{vehicle.name}': median {med:.4g} V, "
                                f"expected {lo:.0f}-{hi:.0f} V ({ns} cells in series x {vmin:g}-{vmax:g} V)",
                          column="battery_voltage_V", hint=hint)

    smin, smax = float(np.nanmin(full["battery_soc_pct"])), float(np.nanmax(full["battery_soc_pct"]))
    smed = float(np.median(_finite(cols["battery_soc_pct"])))
    checks["battery_soc_pct"] = {"min_pct": smin, "max_pct": smax, "check": "percent, not a fraction 0-1"}
    if 0.0 <= smin and smax <= 1.0 and smax > 0.0:
        raise IngestError(path, f"SOC values run from {smin:.3g} to {smax:.3g}; expected percent (0-100)",
                          column="battery_soc_pct", hint="looks like a fraction 0-1 (multiply by 100)")
    if not -5.0 <= smed <= 105.0:
        raise IngestError(path, f"SOC median {smed:.4g} %; expected 0-100 %", column="battery_soc_pct",
                          hint="looks like per mille (divide by 10)" if 0 <= smed <= 1000 else None)

    for col, (tlo, thi) in (("battery_temp_C", (-50.0, 100.0)), ("ambient_temp_C", (-60.0, 70.0))):
        if col not in cols:
            continue
        x = _finite(cols[col])
        if len(x) == 0:
            continue
        tmed = float(np.median(x))
        checks[col] = {"median_C": tmed, "expected_C": [tlo, thi]}
        if not tlo <= tmed <= thi:
            hint = "looks like kelvin (subtract 273.15)" if 200.0 <= tmed <= 400.0 else None
            raise IngestError(path, f"median {tmed:.4g} degC is implausible; expected {tlo:g} to {thi:g} degC",
                              column=col, hint=hint)

    r = float(vehicle.wheel_radius_m)
    ratio = float(topology(vehicle).ratio)
    kmh_per_wheel_rpm = 2.0 * math.pi * r * 60.0 / 1000.0
    v = cols["vehicle_speed_kmh"]
    motor = cols["motor_speed_rpm"]
    with np.errstate(invalid="ignore"):
        locked = cols["lockup_clutch"] == 1.0
    wheel = cols.get("wheel_speed_rpm")
    if wheel is not None and len(_finite(wheel)) == 0:
        wheel = None
    if wheel is not None:
        f, n = _abs_ratio(v, wheel * kmh_per_wheel_rpm)
        checks["vehicle_speed_kmh"] = {"reference": "wheel_speed_rpm x 2 pi wheel_radius_m x 60/1000",
                                       "ratio": f, "samples": n, "status": _status(f, tol)}
        if f is not None and abs(f - 1.0) > tol:
            hint, col = _speed_unit_hint(f, "wheel_speed_rpm", f"check both units and the vehicle's wheel_radius_m "
                                                                  f"({r:g} m)")
            raise IngestError(path, f"vehicle_speed_kmh is {f:.3g} x the speed from wheel_speed_rpm (wheel radius "
                                    f"{r:g} m); expected about 1", column=col, hint=hint)
        fm, nm = _abs_ratio(motor, wheel * ratio, locked)
        checks["motor_speed_rpm"] = {"reference": f"wheel_speed_rpm x total ratio {ratio:g}, lockup engaged",
                                     "ratio": fm, "samples": nm, "status": _status(fm, tol)}
        if fm is not None and abs(fm - 1.0) > tol:
            hint = ("motor_speed_rpm looks like rad/s (multiply by 60/(2 pi) = 9.549)" if _near(fm, RPM_TO_RADPS)
                    else f"check the unit and the vehicle's total driveline ratio ({ratio:g})")
            raise IngestError(path, f"motor_speed_rpm is {fm:.3g} x wheel_speed_rpm x the total ratio {ratio:g} while "
                                    "the lockup clutch is engaged; expected about 1", column="motor_speed_rpm",
                              hint=hint)
    else:
        f, n = _abs_ratio(v, motor / ratio * kmh_per_wheel_rpm, locked)
        checks["vehicle_speed_kmh"] = {"reference": f"motor_speed_rpm / total ratio {ratio:g} x 2 pi wheel_radius_m "
                                                    "x 60/1000, lockup engaged",
                                       "ratio": f, "samples": n, "status": _status(f, tol)}
        if f is not None and abs(f - 1.0) > tol:
            hint, col = _speed_unit_hint(f, "motor_speed_rpm", f"check both units, the vehicle's wheel_radius_m "
                                                                  f"({r:g} m) and total driveline ratio ({ratio:g})")
            raise IngestError(path, f"vehicle_speed_kmh is {f:.3g} x the speed from motor_speed_rpm (total ratio "
                                    f"{ratio:g}, wheel radius {r:g} m) while the lockup clutch is engaged; expected "
                                    "about 1", column=col, hint=hint)
    return checks


def _status(ratio, tol):
    if ratio is None:
        return f"skipped: fewer than {MIN_UNIT_SAMPLES} samples with both speeds well above zero"
    return "ok" if abs(ratio - 1.0) <= tol else "failed"



# ----------------------------------------------------------------------------- between channels

#: Fewest driving samples (motor power well above zero) the checks between channels need; a log
#: with fewer (a bench log whose current comes from a cycler while the motor is idle) skips them.
MIN_DRIVING_SAMPLES = 50
#: A driving sample has |motor torque x speed| above this, and above 20 % of its 95th percentile.
MIN_DRIVING_POWER_W = 2000.0
#: Plausible median of (pack voltage x current) / (motor torque x speed) while the motor drives:
#: 1 / (motor and inverter efficiency) plus the auxiliaries' share (shipped logs: 1.16-1.38).
POWER_RATIO_RANGE = (0.5, 3.0)
#: A pack colder than the ambient by more than this [K] (median) must warm during the log ...
TEMP_GAP_K = 5.0
#: ... by at least this much [K] (losses and the ambient both heat it).
MIN_WARMING_K = 1.0


def _driving(cols) -> np.ndarray | None:
    """The samples where the motor drives or regenerates with a clear power; None for too few."""
    with np.errstate(invalid="ignore", over="ignore"):
        p_mech = np.asarray(cols["motor_torque_Nm"], float) * np.asarray(cols["motor_speed_rpm"], float) * RPM_TO_RADPS
        p_el = np.asarray(cols["battery_voltage_V"], float) * np.asarray(cols["battery_current_A"], float)
        ok = np.isfinite(p_mech) & np.isfinite(p_el)
        if np.count_nonzero(ok) < MIN_DRIVING_SAMPLES:
            return None
        level = max(MIN_DRIVING_POWER_W, 0.2 * float(np.percentile(np.abs(p_mech[ok]), 95)))
        drive = ok & (p_mech > level)
    if np.count_nonzero(drive) < MIN_DRIVING_SAMPLES:
        return None
    return p_el[drive] / p_mech[drive]


def check_channels(path: Path, cols: dict[str, np.ndarray]) -> None:
    """Plausibility between channels (docs/ingest.md), on logs with enough driving samples:

    - the pack's electrical power (voltage x current) against the motor's mechanical power
      (torque x speed) while the motor drives: same sign, ratio within :data:`POWER_RATIO_RANGE`
      (swapped ``motor_torque_Nm`` / ``battery_current_A`` give 5-25; a current logged with charge
      positive gives a negative ratio);
    - the pack temperature against the ambient: a pack more than :data:`TEMP_GAP_K` colder than
      the ambient while the motor works must warm by :data:`MIN_WARMING_K` (swapped
      ``battery_temp_C`` / ``ambient_temp_C`` show a "pack" colder than the air that stays cold).

    A bench log (motor idle, current from a cycler) has no driving samples and is not checked.
    """
    ratios = _driving(cols)
    if ratios is None:
        return
    ratio = float(np.median(ratios))
    lo, hi = POWER_RATIO_RANGE
    cols_named = "columns 'battery_current_A', 'motor_torque_Nm'"
    if ratio < 0:
        raise IngestError(path, f"{cols_named}: the pack current is negative (charging) while the motor drives "
                                f"(median pack power / motor power {ratio:.2f}); expected positive = discharging",
                          hint="the logger counts charge as positive: negate battery_current_A")
    if not lo <= ratio <= hi:
        raise IngestError(path, f"{cols_named}: pack power (voltage x current) is {ratio:.3g} x the motor power "
                                f"(torque x speed) while the motor drives; expected {lo:g}-{hi:g}",
                          hint="check that the two columns are not swapped, and their units")
    if "ambient_temp_C" not in cols:
        return
    pack, air = np.asarray(cols["battery_temp_C"], float), np.asarray(cols["ambient_temp_C"], float)
    ok = np.isfinite(pack) & np.isfinite(air)
    if np.count_nonzero(ok) < 2 * MIN_DRIVING_SAMPLES:
        return
    gap = float(np.median(pack[ok] - air[ok]))
    n = max(MIN_DRIVING_SAMPLES, np.count_nonzero(ok) // 20)  # the first and the last 5 %
    warming = float(np.median(pack[ok][-n:]) - np.median(pack[ok][:n]))
    if gap < -TEMP_GAP_K and warming < MIN_WARMING_K:
        raise IngestError(path, f"columns 'battery_temp_C', 'ambient_temp_C': the pack is {-gap:.1f} K colder than "
                                f"the ambient and warms by only {warming:.1f} K while the motor works; a pack with "
                                f"losses is warmer than the air or warms towards it",
                          hint="check that the two columns are not swapped")
