"""Pack x charger sizing for the shift: the smallest whole-subpack pack and charger that carry it.

Packs are 1..``max_subpacks`` identical subpacks of each type in the design stage's catalogue
(config ``design.battery.subpacks``), built with the design stage's own
:func:`rigenergy.study.design.battery_sizing.pack_overrides` (the vehicle mass swaps the installed pack for
the new one). Each pack is simulated over the shift at full charging power for every candidate
charger rating (every connected period's charger replaced). A point passes when the shift
completes with the SOC window and the temperature limits held and ends at its end SOC; otherwise
the limit that failed first is recorded. The chosen point is the pack of least energy that passes
with some charger, with the smallest such charger.
"""

from __future__ import annotations

from typing import Mapping, Sequence


from rigenergy.errors import ShiftInfeasibleError
from rigenergy.io.files import write_json
from rigenergy.parameters.vehicle import Vehicle, load_vehicle, with_values
from rigenergy.study.design.battery_sizing import pack_overrides
from rigenergy.study.shift.description import W_PER_KW, Shift, load_shift
from rigenergy.study.shift.machine import machine
from rigenergy.study.shift.settings import ShiftSettings, settings_of
from rigenergy.study.shift.batch import simulate_shifts

#: Outcome codes of a map cell, in the order the figure draws them.
OUTCOMES = ("feasible", "SOC window", "end SOC", "temperature", "charger", "battery power", "motor torque")


def _outcome(m, r) -> dict:
    """The map cell of one simulated point: a ShiftResult or the ShiftInfeasibleError it raised."""
    if isinstance(r, ShiftInfeasibleError):
        return {"outcome": r.limit, "period": r.period, "time_s": r.time_s, "message": str(r),
                "pack_energy_kWh": m.pack_energy_kWh}
    s = r.summary
    outcome = "feasible" if s["end_soc_met"] else "end SOC"
    return {"outcome": outcome, "soc_min_pct": s["soc_min_pct"], "soc_end_pct": s["soc_end_pct"],
            "battery_peak_C": s["battery_peak_C"], "years_to_end_of_life": r.ageing["years_to_end_of_life"],
            "grid_kWh": s["grid_kWh"], "pack_energy_kWh": m.pack_energy_kWh}


def _points(vehicle: Vehicle, shifts: Sequence[Shift], settings: ShiftSettings) -> list[dict]:
    """The map cells of one pack with every shift (one per charger rating), simulated as one batch
    (:func:`rigenergy.study.shift.batch.simulate_shifts`: the numbers of each shift alone). The
    machine depends on the vehicle and the shift's air, not on its charger."""
    m = machine(vehicle, shifts[0], settings)
    return [_outcome(m, r) for r in simulate_shifts(m, shifts)]


def size_for_shift(vehicle: Vehicle, shift: Shift, settings: ShiftSettings, subpacks: Sequence[Mapping],
                   installed_pack_mass_kg: float) -> dict:
    """The feasibility map (packs sorted by energy x charger ratings) and the chosen point."""
    packs = []
    for sp in subpacks:
        for n in range(1, settings.sizing.max_subpacks + 1):
            v = with_values(vehicle, pack_overrides(vehicle, sp, n, installed_pack_mass_kg, shift.initial_soc_pct))
            packs.append((sp["name"], n, v))
    rows = []
    ratings = settings.sizing.charger_ratings_kW
    for name, n, v in packs:
        points = _points(v, [shift.with_charger_limit(rating * W_PER_KW) for rating in ratings], settings)
        for rating, pt in zip(ratings, points):
            rows.append({"subpack": name, "n_subpacks": n, "label": f"{n} x {name}", "charger_kW": float(rating),
                         "pack_mass_kg": float(v.mass_kg), **pt})
    energies = sorted({(r["pack_energy_kWh"], r["label"]) for r in rows})
    ok = [r for r in rows if r["outcome"] == "feasible"]
    chosen = min(ok, key=lambda r: (r["pack_energy_kWh"], r["charger_kW"])) if ok else None
    return {"packs": [lab for _, lab in energies], "pack_energy_kWh": [e for e, _ in energies],
            "charger_ratings_kW": [float(c) for c in settings.sizing.charger_ratings_kW], "points": rows,
            "chosen": chosen, "outcomes": list(OUTCOMES),
            "feasible_points": len(ok), "points_total": len(rows)}


def sizing_stage(vehicle_path, shift_path, settings_mapping: Mapping | None, subpacks, installed_pack_mass_kg: float,
                 out_path) -> dict:
    """Rule ``shift_sizing``: the feasibility map (``sizing.json``)."""
    res = size_for_shift(load_vehicle(vehicle_path), load_shift(shift_path), settings_of(settings_mapping),
                         subpacks, installed_pack_mass_kg)
    write_json(out_path, res)
    return res
