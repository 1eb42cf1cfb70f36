"""The discrepancy stage: analyse the cleaned logs, write findings.json, model_patch.yaml and the
figures (docs/discrepancy.md). :func:`run_tables` is rule ``discrepancy``'s job, :func:`run_raw`
the command line's.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path

import pandas as pd
import yaml

from rigenergy.io.files import write_json, write_text
from rigenergy.parameters.effects import EFFECTS
from rigenergy.parameters.patch import patch_overrides
from rigenergy.parameters.vehicle import Vehicle, load_vehicle, with_values
from rigenergy.study.discrepancy.analysis import findings as findings_of
from rigenergy.study.discrepancy.analysis import residual_series, run_analysis
from rigenergy.study.discrepancy.figures import write_figures
from rigenergy.study.discrepancy.record import rounded
from rigenergy.study.discrepancy.settings import Settings, load_calibration
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.logfile import read_log
from rigenergy.study.ingest.manifest import read_manifest


def transmission_overrides(path: str | Path | None) -> dict:
    """Dotted overrides from the estimation stage's transmission.json (empty without one)."""
    if not path or not Path(path).is_file():
        return {}
    est = json.loads(Path(path).read_text(encoding="utf-8"))["estimate"]
    return {"driveline.transmission.inertia_kgm2": est["inertia_kgm2"],
            "driveline.transmission.coulomb_friction_Nm": est["coulomb_friction_Nm"],
            "driveline.transmission.viscous_friction_Nms": est["viscous_friction_Nms_per_rad"]}


def model_patch(findings: dict, vehicle: Vehicle) -> dict:
    """The model patch: named effects with fitted magnitudes and uncertainties, and the dotted
    vehicle overrides that add the plant effects (sensor effects correct the logs instead);
    :func:`rigenergy.parameters.patch.apply_patch` reads it."""
    effects = {e["id"]: e["value"] for e in findings["effects"]}
    return {"format_version": 1, "verdict": findings["verdict"],
            "effects": {e["id"]: {"magnitude": e["value"], "uncertainty": e["uncertainty"], "unit": e["unit"],
                                  "kind": EFFECTS[e["id"]].kind, "meaning": EFFECTS[e["id"]].meaning,
                                  "ambiguous_with": e["ambiguous_with"], "partial": e["partial"]}
                        for e in findings["effects"]},
            "overrides": {**patch_overrides(vehicle, effects),  # the RC pair's fitted time constant (issue 13)
                          **{"battery.rc_tau_s": e["tau_s"] for e in findings["effects"] if "tau_s" in e}},
            "sensor_corrections": {k: v for k, v in effects.items() if EFFECTS[k].kind == "sensor"}}


def run_stage(logs: list[tuple], out_dir: str | Path, settings: Settings = Settings(),
              transmission_path: str | Path | None = None, figures_dir: str | Path | None = None,
              calibration_path: str | Path | None = None) -> dict:
    """Analyse ``logs`` (id, table, vehicle[, source: 'vehicle', 'bench' or None = detected]), write findings.json, model_patch.yaml and figures.
    With ``calibration_path`` the margin, thresholds and gap floors come from that calibration."""
    t0 = time.perf_counter()
    cal = load_calibration(calibration_path)
    settings = settings.calibrated(cal)
    over = transmission_overrides(transmission_path)
    logs = [(lg[0], lg[1], with_values(lg[2], over) if over else lg[2], *lg[3:]) for lg in logs]
    analysis = run_analysis(logs, settings)
    findings = findings_of(analysis)
    findings["transmission"] = {"source": str(transmission_path) if over else "vehicle file", "values": over}
    findings["calibration"] = ({"source": str(calibration_path), "seeds": cal["seeds"], "largest_gain": cal["largest_gain"],
                                **cal["settings"]} if cal else {"source": "built-in defaults (Settings)"})
    findings = rounded(findings)
    findings["seconds"] = round(time.perf_counter() - t0, 3)
    out_dir = Path(out_dir)
    write_json(out_dir / "findings.json", findings)
    patch = rounded(model_patch(findings, logs[0][2]))
    write_text(out_dir / "model_patch.yaml", "# Model patch of the discrepancy stage (docs/discrepancy.md)\n"
               + yaml.safe_dump(patch, sort_keys=True))
    if figures_dir is not None:
        write_figures(residual_series(analysis), findings, figures_dir)
    return findings


def run_tables(ids: list[str], tables: list[str | Path], vehicle_of: Mapping[str, str | Path], out_dir: str | Path,
               settings: Mapping | None = None, transmission_path: str | Path | None = None,
               figures_dir: str | Path | None = None, calibration_path: str | Path | None = None,
               source_of: Mapping[str, str | None] | None = None) -> dict:
    """Rule discrepancy: the cleaned tables (Parquet, one per log id) of the ingest stage, each with
    its vehicle file and the manifest's ``source`` (``source_of``; missing: detected), then
    :func:`run_stage` with the config's ``settings`` (:meth:`Settings.from_mapping`)."""
    source_of = source_of or {}
    logs = [(i, pd.read_parquet(t), load_vehicle(vehicle_of[i]), source_of.get(i)) for i, t in zip(ids, tables)]
    return run_stage(logs, out_dir, Settings.from_mapping(settings), transmission_path, figures_dir, calibration_path)


def run_raw(raw_dir: str | Path, out_dir: str | Path, vehicles_dir: str | Path = "config/vehicles",
            settings: Settings = Settings(), transmission_path=None, figures: bool = True,
            calibration_path=None) -> dict:
    """The CLI: read and clean the raw logs of ``raw_dir`` (manifest), then :func:`run_stage`."""
    logs = []
    for e in read_manifest(raw_dir, vehicles_dir):
        vehicle = load_vehicle(e.vehicle_path)
        table, _ = clean_log(read_log(e.file), vehicle)
        logs.append((e.id, table, vehicle, e.source))
    return run_stage(logs, out_dir, settings, transmission_path, Path(out_dir) / "figures" if figures else None,
                     calibration_path)
