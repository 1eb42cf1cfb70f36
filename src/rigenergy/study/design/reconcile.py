"""One boomer, many numbers: the reconciliation of the duty energy, the vehicle mass and the pack
each report section states for the boomer (``results/design/reconciliation.json``).

Each row rebuilds the vehicle its stage used, from the same files and records the stage read
(the boomer file; the scaled parameters, 3.4.1; the sized pack, 3.4.2; the sized motor), reads
the energy the stage wrote, and states *why* it differs from the reference row (the design
boomer of the configuration comparison, central): every difference of the vehicle model (which
design records it carries, mass, pack, motor, transmission), of the simulation (mode, cycle rate)
or of the route is listed, with the energy gap it leaves.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

import numpy as np

from rigenergy.io.files import write_json
from rigenergy.parameters.vehicle import Vehicle, load_vehicle
from rigenergy.study.design.motor_sizing import design_boomer
from rigenergy.study.design.records import design_vehicle

REFERENCE = "configurations"


def pack_energy_kWh(vehicle: Vehicle) -> float:
    """Pack energy from its cells: n_s n_p capacity x the cell's mean OCV over its table (kWh)."""
    b = vehicle.battery
    ocv = float(np.trapezoid(b.ocv_cell_V, b.ocv_soc_pct) / (b.ocv_soc_pct[-1] - b.ocv_soc_pct[0]))
    return float(b.cells_in_series * b.cells_in_parallel * b.cell.capacity_Ah * ocv / 1e3)


def model_of(vehicle: Vehicle) -> dict:
    """What distinguishes one boomer model from another."""
    tr = vehicle.driveline.transmission
    return {"mass_kg": float(vehicle.mass_kg), "pack_kWh": pack_energy_kWh(vehicle),
            "pack_cells": f"{int(vehicle.battery.cells_in_series)}s{int(vehicle.battery.cells_in_parallel)}p "
                          f"{float(vehicle.battery.cell.capacity_Ah):g} Ah",
            "motor_max_torque_Nm": float(vehicle.motor.max_torque_Nm), "motor_mass_kg": float(vehicle.motor.mass_kg),
            "transmission_inertia_kgm2": float(tr.inertia_kgm2), "coulomb_friction_Nm": float(tr.coulomb_friction_Nm),
            "viscous_friction_Nms": float(tr.viscous_friction_Nms), "configuration": vehicle.driveline.configuration}


def _read(path) -> dict | None:
    p = Path(path) if path is not None else None
    return json.loads(p.read_text(encoding="utf-8")) if p is not None and p.is_file() else None


def _why(row: Mapping, ref: Mapping) -> list[str]:
    """The differences of a row's model and run from the reference row, in words."""
    m, r = row["model"], ref["model"]
    out = []
    if row["records"] != ref["records"]:
        missing = [x for x in ref["records"] if x not in row["records"]]
        if missing:
            out.append("without " + ", ".join(missing))
    if abs(m["transmission_inertia_kgm2"] - r["transmission_inertia_kgm2"]) > 1e-9 or \
            abs(m["coulomb_friction_Nm"] - r["coulomb_friction_Nm"]) > 1e-9:
        out.append(f"transmission J {m['transmission_inertia_kgm2']:.3g} kg m^2, coulomb {m['coulomb_friction_Nm']:.3g} N m "
                   f"(reference {r['transmission_inertia_kgm2']:.3g}, {r['coulomb_friction_Nm']:.3g})")
    if abs(m["pack_kWh"] - r["pack_kWh"]) > 0.05:
        out.append(f"pack {m['pack_cells']} ({m['pack_kWh']:.1f} kWh) instead of {r['pack_cells']} ({r['pack_kWh']:.1f} kWh)")
    if abs(m["motor_max_torque_Nm"] - r["motor_max_torque_Nm"]) > 0.5:
        out.append(f"motor {m['motor_max_torque_Nm']:.0f} N m, {m['motor_mass_kg']:.0f} kg instead of the sized "
                   f"{r['motor_max_torque_Nm']:.0f} N m, {r['motor_mass_kg']:.0f} kg")
    if abs(m["mass_kg"] - r["mass_kg"]) > 0.5:
        out.append(f"mass {m['mass_kg']:.0f} kg ({m['mass_kg'] - r['mass_kg']:+.0f} kg)")
    if row["mode"] != ref["mode"]:
        out.append(f"{row['mode']} model (forward, driver and clutch dynamics)")
    if row.get("resample_Hz") != ref.get("resample_Hz"):
        out.append(f"cycle resampled to {row['resample_Hz']:g} Hz" if row.get("resample_Hz") else "cycle at its own rate")
    if row["cycle"] != ref["cycle"]:
        out.append(f"another route ({row['cycle']}): its energy is not comparable")
    return out


def reconciliation(vehicle_path, scaled_path, battery_path, requirements_path, files: Mapping[str, str | Path | None],
                   design_cycle: str = "boomer_ramp", gear_resample_Hz: float | None = None,
                   sensitivity_resample_Hz: float | None = None, validation: Mapping[str, str | Path] | None = None) -> dict:
    """Rows per report section: ``section``, ``stage`` (rule), ``file``, ``records`` (design
    records in the model), ``model`` (:func:`model_of`), ``mode``, ``cycle``, ``resample_Hz``,
    ``energy_kWh`` (None where the stage writes none), ``gap_kWh`` / ``gap_pct`` to the reference,
    ``why`` (list of differences, empty = the same model). ``files``: ``simulate_qss``,
    ``simulate_dynamic``, ``sensitivity``, ``battery``, ``requirements``, ``configurations``,
    ``gear``, ``ddp``, ``discrepancy`` (results files; missing ones are left out). ``validation``
    (log -> results/validation/battery/<log>.json) adds ``logs``: the battery validation's
    voltage error against the discrepancy stage's "before" of the same log, and why they differ."""
    file_boomer = load_vehicle(vehicle_path)
    sized_pack = design_vehicle(vehicle_path, scaled_path, battery_path)
    final = design_boomer(vehicle_path, scaled_path, battery_path, requirements_path)
    rec_all = ["scaled parameters", "sized pack", "sized central motor"]
    data = {k: _read(v) for k, v in files.items()}
    rows = []

    def add(section, stage, key, vehicle, records, energy, mode="qss", cycle=design_cycle, rate=None):
        if data.get(key) is None:
            return
        rows.append({"section": section, "stage": stage, "file": str(files[key]), "records": records,
                     "model": model_of(vehicle), "mode": mode, "cycle": cycle, "resample_Hz": rate,
                     "energy_kWh": None if energy is None else float(energy)})

    d = data
    add("Duty-cycle energy breakdown", "simulate", "simulate_qss", file_boomer, [],
        d["simulate_qss"]["battery_energy_kWh"] if d.get("simulate_qss") else None)
    add("Duty cycle, dynamic model", "simulate", "simulate_dynamic", file_boomer, [],
        d["simulate_dynamic"]["battery_energy_kWh"] if d.get("simulate_dynamic") else None, mode="dynamic")
    add("Sensitivity", "sensitivity", "sensitivity", final, rec_all,
        d["sensitivity"]["energy_base_kWh"] if d.get("sensitivity") else None, rate=sensitivity_resample_Hz)
    add("Battery sizing", "size_battery", "battery", sized_pack, rec_all[:2],
        d["battery"]["chosen"]["cycle_energy_kWh"] if d.get("battery") else None)
    add("Motor requirements", "motor_requirements", "requirements", final, rec_all, None)
    if d.get("configurations"):
        add("Configuration comparison (central)", "compare_configurations", "configurations", final, rec_all,
            d["configurations"]["configurations"]["central"]["cycles"][design_cycle]["energy_kWh"])
    if d.get("gear") and "central" in d["gear"].get("configurations", {}):
        add("Gear ratio (central, before)", "optimise_gear", "gear", final, rec_all,
            d["gear"]["configurations"]["central"]["before_after"]["before"]["energy_kWh"], rate=gear_resample_Hz)
    if d.get("ddp"):
        add("Speed optimisation (boomer case)", "ddp", "ddp", file_boomer, [], None, cycle=d["ddp"].get("route", "route"))
    ref = next((r for r in rows if r["stage"] == "compare_configurations"), rows[0] if rows else None)
    for r in rows:
        r["why"] = _why(r, ref)
        if r["energy_kWh"] is not None and ref["energy_kWh"] is not None and r["cycle"] == ref["cycle"]:
            r["gap_kWh"] = r["energy_kWh"] - ref["energy_kWh"]
            r["gap_pct"] = 100 * r["gap_kWh"] / ref["energy_kWh"]
        else:
            r["gap_kWh"] = r["gap_pct"] = None
    logs = []
    for lid, path in (validation or {}).items():
        v, f = _read(path), data.get("discrepancy")
        sig = ((f or {}).get("logs", {}).get(lid, {}).get("signals", {}).get("voltage")) if f else None
        if v is None or sig is None:
            continue
        logs.append({"log": lid, "validation_voltage_rms_V": float(v["voltage_rms_V"]),
                     "discrepancy_voltage_rms_before_V": float(sig["rms_before"]),
                     "difference_V": float(sig["rms_before"]) - float(v["voltage_rms_V"]),
                     "why": "the same pack model on the same log, two SOC replays: the battery validation restarts "
                            "its coulomb count from the BMS's SOC at every logged segment (study/validation/compare.py); "
                            "the discrepancy stage carries the model's own coulomb count through the log and "
                            "emulates the BMS separately (study/discrepancy/signals.py), so its voltage residual "
                            "includes the SOC drift the validation re-anchors away"})
    return {"reference": ref["section"] if ref else None, "rows": rows, "logs": logs,
            "note": "energy = battery (cell) energy over the duty cycle; pack = cells x capacity x mean cell OCV"}


def reconciliation_files(vehicle_path, scaled_path, battery_path, requirements_path, files: Mapping, out_path,
                         design_cycle: str = "boomer_ramp", gear_resample_Hz=None, sensitivity_resample_Hz=None,
                         validation: Mapping | None = None, log=None) -> dict:
    """Rule ``reconcile_design``: :func:`reconciliation` written to ``out_path``."""
    rec = reconciliation(vehicle_path, scaled_path, battery_path, requirements_path, files, design_cycle,
                         gear_resample_Hz, sensitivity_resample_Hz, validation)
    write_json(out_path, rec)
    if log is not None:
        for r in rec["rows"]:
            log.info("%s: %s kWh, %.0f kg; %s", r["section"], r["energy_kWh"], r["model"]["mass_kg"], "; ".join(r["why"]))
    return rec


__all__ = ["pack_energy_kWh", "model_of", "reconciliation", "reconciliation_files"]
