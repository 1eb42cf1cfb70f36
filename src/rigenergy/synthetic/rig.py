"""The virtual test rig: a higher-fidelity "truth" simulation of the test vehicle that writes
logger exports in the format users give us (format_version 1, see docs/rig.md and data/raw/README.md).

The rig drives the study model's own components (the dynamic model of :mod:`rigenergy.simulation.dynamic`)
with physics the study model does not assume -- a lumped battery thermal model, hidden effects
from :mod:`rigenergy.parameters.effects`, kick-down opening of the lockup clutch -- and with true
transmission parameters known only to the rig. The logger then adds what real exports have: a
BMS SOC that drifts from coulomb counting with the nominal capacity, sensor noise and
quantisation, time-stamp jitter, dropped rows, gaps and empty cells. Everything random comes
from ``numpy.random.default_rng`` seeded from the command line's ``--seed``; the same scenario
and seed give the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from rigenergy.units import RADPS_TO_RPM
from rigenergy import __version__
from rigenergy.io.config import load_validated
from rigenergy.simulation.cycle import Cycle, cycle_from_segments
from rigenergy.simulation.dynamic import simulate_dynamic
from rigenergy.parameters.effects import EFFECTS, apply_plant_effects
from rigenergy.errors import ConfigError
from rigenergy.io.files import atomic_path, write_text
from rigenergy.io.logformat import COLUMNS, FORMAT_VERSION, MANIFEST_NAME
from rigenergy.simulation.ledger import summarise
from rigenergy.parameters.vehicle import Vehicle, get_value, load_vehicle, with_values

DEFAULT_NOISE = {"vehicle_speed_kmh": 0.03, "wheel_speed_rpm": 0.1, "motor_speed_rpm": 1.5, "motor_torque_Nm": 2.0,
                 "battery_voltage_V": 0.25, "battery_current_A": 0.4, "battery_temp_C": 0.05, "ambient_temp_C": 0.2}
DEFAULT_RESOLUTION = {"vehicle_speed_kmh": 0.01, "wheel_speed_rpm": 0.01, "motor_speed_rpm": 0.5,
                      "motor_torque_Nm": 0.1, "battery_voltage_V": 0.1, "battery_current_A": 0.1,
                      "battery_soc_pct": 0.1, "battery_temp_C": 0.1, "grade_pct": 0.1, "ambient_temp_C": 0.5}
DECIMALS = {"time_s": 3, "vehicle_speed_kmh": 2, "motor_speed_rpm": 1, "motor_torque_Nm": 1, "lockup_clutch": 0,
            "battery_voltage_V": 1, "battery_current_A": 1, "battery_soc_pct": 1, "battery_temp_C": 1,
            "wheel_speed_rpm": 2, "grade_pct": 1, "ambient_temp_C": 1}
RIG_DT_S = 0.002  # 2 ms: the converter-pump dynamics (time constant ~70 ms) converged


@dataclass(frozen=True)
class Scenario:
    name: str
    spec: dict
    nominal: Vehicle
    truth: Vehicle


def load_scenario(name: str, scenarios_path: str | Path = "config/rig/scenarios.yaml",
                  vehicles_dir: str | Path = "config/vehicles") -> Scenario:
    """A named scenario with its nominal and true vehicles."""
    data = load_validated(scenarios_path, "rig")
    if name not in data["scenarios"]:
        raise ConfigError(scenarios_path, f"unknown scenario; defined: {', '.join(data['scenarios'])}", key=name)
    spec = data["scenarios"][name]
    nominal = load_vehicle(Path(vehicles_dir) / f"{spec['vehicle']}.yaml")
    try:
        truth = with_values(nominal, spec["truth"])
        truth = apply_plant_effects(truth, spec["effects"])
    except KeyError as exc:
        raise ConfigError(scenarios_path, str(exc).strip("'\""), key=f"{name}") from None
    ids = [log["id"] for log in spec["logs"]]
    if len(set(ids)) != len(ids):
        raise ConfigError(scenarios_path, "log ids must be unique", key=f"{name}.logs")
    return Scenario(name, spec, nominal, truth)


def _drive(truth: Vehicle, log: dict) -> tuple[Cycle, object]:
    cyc = cycle_from_segments({"name": log["id"], "sample_rate_Hz": 10.0, "repeat": log["cycle"].get("repeat", 1),
                               "segments": log["cycle"]["segments"]}, f"scenario log {log['id']}")
    vehicle = with_values(truth, {"battery.initial_soc_pct": float(log["start_soc_pct"]),
                                  "battery.temperature_C": float(log["battery_temp_C"]),
                                  "battery.ambient_C": float(log["ambient_temp_C"])})
    return cyc, simulate_dynamic(vehicle, cyc, dt_s=RIG_DT_S, output_dt_s=0.1)


BMS_REST_S = 20.0          # standstill this long lets the BMS re-estimate SOC from the OCV
BMS_REST_TAU_S = 15.0      # how fast it pulls its SOC towards that estimate
BMS_OCV_ERROR_PCT = 0.5    # standard deviation of an OCV-based SOC estimate (LFP plateau)


def bms_soc(true_soc, current_A, speed_mps, dt_s, nominal_capacity_Ah, soc0, rng):
    """The BMS's SOC: coulomb counting of its own current measurement with the nominal capacity
    (so it drifts when the capacity has faded or the sensor is offset), pulled towards an
    OCV-based estimate of the true SOC (with an error) after 20 s at a standstill."""
    n = len(true_soc)
    still = speed_mps < 0.01
    run = np.zeros(n)
    for k in range(1, n):
        run[k] = run[k - 1] + dt_s[k - 1] if still[k] else 0.0
    gain = np.where(run >= BMS_REST_S, 1.0 - np.exp(-dt_s / BMS_REST_TAU_S), 0.0)
    ocv_err = rng.normal(0.0, BMS_OCV_ERROR_PCT)
    step = -100.0 * current_A * dt_s / (3600.0 * nominal_capacity_Ah)
    out = np.empty(n)
    soc = soc0
    for k in range(n):
        out[k] = soc
        soc = soc + step[k] + gain[k] * (true_soc[k] + ocv_err - soc)
    return out


def _quantise(x: np.ndarray, step: float) -> np.ndarray:
    return np.round(x / step) * step


def logger_table(scenario: Scenario, log: dict, cycle: Cycle, result, rng: np.random.Generator) -> dict:
    """What the logger records (columns -> arrays, NaN = empty cell) from the rig's signals."""
    sens = scenario.spec.get("sensors", {})
    noise = {**DEFAULT_NOISE, **sens.get("noise", {})}
    res = {**DEFAULT_RESOLUTION, **sens.get("resolution", {})}
    effects = scenario.spec.get("effects", {})
    s = result.series
    n = len(result.time_s)
    t_nom = result.time_s
    truth = scenario.truth
    r = truth.wheel_radius_m
    current = s["battery_current_A"] + effects.get("current_sensor_offset", 0.0)
    bms = bms_soc(s["soc_pct"], current, s["speed_mps"], result.dt_s, scenario.nominal.battery.capacity_Ah,
                  float(log["start_soc_pct"]), rng)
    idx = np.clip(np.searchsorted(cycle.time_s, t_nom, side="right") - 1, 0, len(cycle.grade) - 1)
    # the grade sensor / survey: a scale (grade_error) and an additive bias in %-points (grade_bias)
    grade_logged = 100.0 * cycle.grade[idx] * (1.0 + effects.get("grade_error", 0.0)) + effects.get("grade_bias", 0.0)
    cols = {
        "vehicle_speed_kmh": s["speed_mps"] * 3.6,
        "motor_speed_rpm": s["motor_speed_radps"] * RADPS_TO_RPM,
        "motor_torque_Nm": s["motor_torque_Nm"],
        "lockup_clutch": (s["lockup_engaged"] >= 0.5).astype(float),
        "battery_voltage_V": s["battery_voltage_V"] * (1.0 + effects.get("voltage_sensor_gain", 0.0)),
        "battery_current_A": current,
        "battery_soc_pct": bms,
        "battery_temp_C": s["battery_temp_C"],
        "wheel_speed_rpm": s["speed_mps"] / r * RADPS_TO_RPM,
        "grade_pct": grade_logged,
        "ambient_temp_C": np.full(n, float(log["ambient_temp_C"])),
    }
    for name, arr in cols.items():
        if name in noise and noise[name] > 0:
            arr = arr + rng.normal(0.0, noise[name], n)
        if name in ("vehicle_speed_kmh", "wheel_speed_rpm", "motor_speed_rpm"):
            arr = np.maximum(arr, 0.0)  # speed sensors do not read negative
        if name in res:
            arr = _quantise(arr, res[name])
        cols[name] = arr + 0.0  # no negative zeros in the file
    jitter = rng.normal(0.0, sens.get("jitter_s", 0.003), n)
    t_log = np.round(t_nom + np.clip(jitter, -0.03, 0.03), 3)
    keep = rng.random(n) >= sens.get("drop_fraction", 0.003)
    for start, length in log.get("gaps", []):
        keep &= ~((t_nom >= start) & (t_nom < start + length))
    keep[0] = True
    table = {"time_s": t_log[keep]}
    for name in COLUMNS[1:]:
        table[name] = cols[name][keep]
    m = int(keep.sum())
    n_empty = int(round(sens.get("empty_cell_fraction", 0.0003) * m * (len(COLUMNS) - 1)))
    if n_empty:
        rows = rng.integers(1, m, n_empty)
        which = rng.integers(1, len(COLUMNS), n_empty)
        for row, c in zip(rows, which):
            table[COLUMNS[c]][row] = np.nan
    return table


def csv_text(table: dict, metadata: list[str]) -> str:
    """Deterministic CSV text: '#' metadata lines, a header, fixed decimals per column, empty = NaN."""
    formatted = []
    for name in COLUMNS:
        arr = np.asarray(table[name], dtype=float)
        txt = np.char.mod(f"%.{DECIMALS[name]}f", arr)
        txt = np.where(np.isnan(arr), "", txt)
        formatted.append(txt)
    rows = np.array(formatted).T
    body = "\n".join(",".join(r) for r in rows)
    head = "".join(f"# {line}\n" for line in metadata)
    return head + ",".join(COLUMNS) + "\n" + body + "\n"


def make_logs(scenario_name: str, seed: int, out_dir: str | Path, truth_path: str | Path | None = None,
              scenarios_path: str | Path = "config/rig/scenarios.yaml",
              vehicles_dir: str | Path = "config/vehicles") -> dict:
    """Write ``manifest.yaml``, one CSV per log (every column of :data:`~rigenergy.io.logformat.COLUMNS`)
    and the truth file; returns the truth record."""
    sc = load_scenario(scenario_name, scenarios_path, vehicles_dir)
    out_dir = Path(out_dir)
    truth_path = Path(truth_path) if truth_path else out_dir / "truth.yaml"
    seeds = np.random.SeedSequence(int(seed)).spawn(len(sc.spec["logs"]))
    manifest = {"format_version": FORMAT_VERSION, "logs": []}
    truth_logs = {}
    texts = {}
    for log, ss in zip(sc.spec["logs"], seeds):
        cycle, result = _drive(sc.truth, log)
        table = logger_table(sc, log, cycle, result, np.random.default_rng(ss))
        meta = [f"logger: rigenergy virtual test rig {__version__} (synthetic data, see README.md)",
                f"scenario: {scenario_name}", f"seed: {int(seed)}", f"log: {log['id']}", f"day: {log['day']}",
                f"start_time: {log['start_time']}", f"sample_rate_Hz: {sc.spec.get('sensors', {}).get('rate_Hz', 10)}",
                f"vehicle: {sc.spec['vehicle']}"]
        texts[f"{log['id']}.csv"] = csv_text(table, meta)
        manifest["logs"].append({"id": log["id"], "file": f"{log['id']}.csv", "vehicle": sc.spec["vehicle"],
                                 "description": log["description"], "ambient_temp_C": log["ambient_temp_C"]})
        summ = summarise(result)
        truth_logs[log["id"]] = {
            "start_soc_pct": float(log["start_soc_pct"]),
            "end_soc_pct": round(float(summ["soc_end_pct"]), 4),
            "battery_energy_kWh": round(float(summ["battery_energy_kWh"]), 4),
            "distance_m": round(float(summ["distance_m"]), 2),
            "duration_s": float(summ["duration_s"]),
            "battery_temp_start_C": float(log["battery_temp_C"]),
            "battery_temp_end_C": round(float(result.series["battery_temp_C"][-1]), 3),
            "lockup_open_s": round(float(np.sum((1 - result.series["lockup_engaged"]) * result.dt_s
                                                * (result.series["speed_mps"] > 0))), 1),
        }
    truth = {
        "scenario": scenario_name, "seed": int(seed), "vehicle": sc.spec["vehicle"],
        "note": "Known only to the rig: the pipeline never reads this file; tests and benchmarks use it "
                "to score what the pipeline recovered.",
        "truth_parameters": {k: float(v) for k, v in sc.spec["truth"].items()},
        "effects": {eid: {"magnitude": float(m), "unit": EFFECTS[eid].unit, "kind": EFFECTS[eid].kind,
                          "meaning": EFFECTS[eid].meaning} for eid, m in sc.spec["effects"].items()},
        "true_values": {name: float(get_value(sc.truth, name)) for name in (
            "driveline.transmission.inertia_kgm2", "driveline.transmission.coulomb_friction_Nm",
            "driveline.transmission.viscous_friction_Nms", "battery.cell.capacity_Ah", "battery.resistance_scale",
            "aux_power_W", "driveline.gearbox.idle_loss_W_per_radps")},
        "logs": truth_logs,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    for fname, text in texts.items():
        write_text(out_dir / fname, text)
    write_text(out_dir / MANIFEST_NAME, "# Logs of the virtual test rig (synthetic; see README.md)\n"
               + yaml.safe_dump(manifest, sort_keys=False, allow_unicode=True))
    with atomic_path(truth_path) as tmp:
        tmp.write_text(yaml.safe_dump(truth, sort_keys=True), encoding="utf-8")
    return truth
