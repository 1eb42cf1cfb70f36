"""The speed optimisation from files to files: the CLI's and the rule's entry."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Mapping

from rigenergy.units import J_PER_KWH
from rigenergy.io.config import load_validated
from rigenergy.io.files import atomic_paths, write_json, write_table
from rigenergy.parameters.vehicle import Vehicle, load_vehicle, with_values
from rigenergy.simulation.cycle import load_cycle, load_route
from rigenergy.simulation.qss import simulate_qss
from rigenergy.study.ddp.figures import write_figures
from rigenergy.study.ddp.optimise import DDPResult, optimise
from rigenergy.study.ddp.options import DDPOptions


def write_outputs(result: DDPResult, trajectory_path: str | Path, summary_path: str | Path) -> None:
    """trajectory.csv and summary.json as one unit: both appear, or neither changes."""
    with atomic_paths(trajectory_path, summary_path) as (tmp_trajectory, tmp_summary):
        write_table(tmp_trajectory, result.trajectory)
        write_json(tmp_summary, result.summary)


def optimise_files(vehicle_path: str | Path, route_path: str | Path, options: DDPOptions | dict | None = None,
                   **kwargs) -> DDPResult:
    """Load a vehicle file and a route (CSV or YAML) and optimise (the CLI's and rule's entry)."""
    if isinstance(options, dict):
        options = DDPOptions.from_mapping(options)
    vehicle = load_vehicle(vehicle_path)
    result = optimise(vehicle, load_route(route_path), options, **kwargs)
    result.summary["route_reference_drive"] = reference_drive(vehicle, route_path, result)
    return result


def reference_drive(vehicle: Vehicle, route_path: str | Path, result: DDPResult) -> dict | None:
    """The route's own drive, as ``simulate`` runs it (a route YAML with ``cruise_speed_kmh``:
    cruise speed capped per section, ramps at ``accel_mps2``), through the quasi-static model;
    None for a CSV route. Left out auxiliaries are left out here too."""
    path = Path(route_path)
    if path.suffix.lower() == ".csv" or "cruise_speed_kmh" not in load_validated(path, "cycle"):
        return None
    if not result.options.auxiliaries:
        vehicle = with_values(vehicle, {"aux_power_W": 0.0})
    cycle = load_cycle(path)
    e = float(simulate_qss(vehicle, cycle).energy_J("battery_internal_power_W")) / J_PER_KWH
    mine = result.summary["energy_kWh"]
    return dict(cruise_speed_kmh=float(load_validated(path, "cycle")["cruise_speed_kmh"]),
                trip_time_s=cycle.duration_s, energy_kWh=e, saving_kWh=e - mine,
                saving_pct=100 * (e - mine) / e if e else None)


def run_case(vehicle_path: str | Path, route_path: str | Path, options: Mapping, trajectory_path: str | Path,
             summary_path: str | Path, figure_paths: Mapping[str, str | Path],
             log: logging.Logger | None = None) -> DDPResult:
    """One case of the workflow (rule ``ddp``): optimise, write trajectory.csv, summary.json and
    the figures, and log the headline numbers."""
    log = log or logging.getLogger(__name__)
    log.info("ddp: %s over %s with %s", vehicle_path, route_path, dict(options))
    result = optimise_files(vehicle_path, route_path, dict(options))
    write_outputs(result, trajectory_path, summary_path)
    write_figures(result, figure_paths)
    s = result.summary
    log.info("energy %.4f kWh, trip %.1f s, lambda %.1f W (binds: %s), constant-speed saving %s kWh, %.2f s",
             s["energy_kWh"], s["trip_time_s"], s["lambda_W"], s["time_limit_binds"],
             None if s["constant_speed"] is None else round(s["constant_speed"]["saving_kWh"], 4), s["runtime_s"])
    return result


def run_cases(cases: Mapping[str, Mapping], log: logging.Logger | None = None) -> dict[str, dict]:
    """Every case of the workflow in one job (rule ``ddp``: one import and one kernel load or
    compile for all cases): :func:`run_case` per case, in name order. ``cases``: name ->
    {vehicle, route, options, trajectory, summary, figures: {name: path}}. Returns name -> summary."""
    log = log or logging.getLogger(__name__)
    out = {}
    for name in sorted(cases):
        c = cases[name]
        log.info("ddp case %s", name)
        out[name] = run_case(c["vehicle"], c["route"], dict(c["options"]), c["trajectory"], c["summary"],
                             dict(c["figures"]), log).summary
    return out


__all__ = ["optimise_files", "write_outputs", "reference_drive", "run_case", "run_cases"]
