"""Stage functions of the estimation (one call per rule or command; also usable from Python).

:func:`estimation_stage` is the workflow rule ``estimate_transmission`` (the cleaned logs of the
ingest stage in, ``results/estimation/transmission.json`` and its figures out);
:func:`estimate_from_raw` is the command ``rigenergy estimate-transmission`` (one raw log, ingested
in memory). Output keys are documented in docs/validation.md. Wall-clock times go to separate
``timings`` files so that everything else is byte-identical from run to run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from rigenergy.errors import ConfigError
from rigenergy.io.config import read_yaml
from rigenergy.io.files import write_json
from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.study.estimation.settings import EstimationSettings
from rigenergy.study.estimation.transmission import (PARAMETERS, TransmissionProblem,
                                                     estimate_transmission, transmission_data)
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.logfile import read_log
from rigenergy.study.ingest.manifest import manifest_path, read_manifest
from rigenergy.study.ingest.settings import IngestSettings


def _strip_times(report: dict) -> tuple[dict, dict]:
    """Split wall times (not reproducible) from the rest of the estimation report."""
    timings = {"runs": [{"method": r["method"], "start": r["start"], "wall_time_s": r["wall_time_s"]}
                        for r in report["runs"]]}
    clean = dict(report)
    clean["runs"] = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in report["runs"]]
    clean["table"] = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in report["table"]]
    return clean, timings


def estimation_stage(fit_tables: dict, validate_tables: dict, vehicle_path, settings: Mapping[str, Any] | None,
                     out_json, out_timings, figures: dict) -> dict:
    """``fit_tables``/``validate_tables``: log id -> cleaned table path. ``settings``: config['estimation']
    (:meth:`EstimationSettings.from_mapping`). ``figures``: name -> path for 'convergence', 'map'
    and 'speed_fit'."""
    # matplotlib only where figures are drawn (the command estimate-transmission draws none)
    from rigenergy.plotting.style import save_figure
    from rigenergy.study.estimation.figures import convergence_figure, objective_map_figure, speed_fit_figure

    vehicle = load_vehicle(vehicle_path)
    st = EstimationSettings.from_mapping(settings)
    fit = [transmission_data(pd.read_parquet(p), vehicle, lid, st.min_interval_samples, st.closing_samples) for lid, p in fit_tables.items()]
    val = [transmission_data(pd.read_parquet(p), vehicle, lid, st.min_interval_samples, st.closing_samples)
           for lid, p in validate_tables.items()]
    report = estimate_transmission(fit, vehicle, st, val)
    clean, timings = _strip_times(report)
    write_json(out_json, clean)
    write_json(out_timings, timings)
    save_figure(convergence_figure(report), figures["convergence"])
    save_figure(objective_map_figure(report), figures["map"])
    problem = TransmissionProblem.for_settings(fit[:1], vehicle, st)
    nominal = [report["nominal"][k] for k in PARAMETERS]
    estimate = [report["estimate"][k] for k in PARAMETERS]
    sim = problem.simulate(np.array([nominal, estimate]))[0]
    save_figure(speed_fit_figure(fit[0], sim[0], sim[1], report), figures["speed_fit"])
    return clean


def estimate_from_raw(raw_dir, log_id: str, method: str, out_dir, config_path="config/config.yaml",
                      vehicles_dir="config/vehicles") -> dict:
    """``rigenergy estimate-transmission``: ingest one log in memory, estimate, write estimate.json.

    Keys: inertia_kgm2, coulomb_friction_Nm, viscous_friction_Nms_per_rad, each with ``_std``,
    correlation, objective (mean squared speed error, (rad/s)^2), rms_rpm, wall_time_s, method,
    evaluations, log, n_samples.
    """
    cfg = read_yaml(config_path)
    entries = {e.id: e for e in read_manifest(raw_dir, vehicles_dir)}
    if log_id not in entries:
        raise ConfigError(manifest_path(raw_dir), f"no log with this id; the manifest has {sorted(entries)}",
                          key=log_id)
    entry = entries[log_id]
    table, _ = clean_log(read_log(entry.file), entry.vehicle, IngestSettings.from_mapping(cfg.get("ingest")))
    st = EstimationSettings.from_mapping(cfg.get("estimation"))
    data = [transmission_data(table, entry.vehicle, log_id, st.min_interval_samples, st.closing_samples)]
    report = estimate_transmission(data, entry.vehicle, st, methods=(method,), maps=False)  # no map is written
    run = report["runs"][0] if method != "slsqp" else min(report["runs"], key=lambda r: r["objective"])
    out = {"log": log_id, "method": report["best_method"], "n_samples": report["n_samples"],
           "objective": report["objective"], "rms_rpm": report["rms_rpm"],
           "wall_time_s": sum(r["wall_time_s"] for r in report["runs"]), "evaluations": sum(r["evaluations"] for r in report["runs"]),
           "correlation": report["correlation"], "parameters_referred_to": report["referred_to"]}
    for k in PARAMETERS:
        out[k] = report["estimate"][k]
        out[f"{k}_std"] = report["std"][k]
    out["best_run_start"] = run["start"]
    write_json(Path(out_dir) / "estimate.json", out)
    return out
