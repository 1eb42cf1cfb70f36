"""Evaluation of the discrepancy workflow on rig logs with known hidden effects (docs/discrepancy.md).

Cases: every effect of the vocabulary alone at a realistic magnitude, pairs, effect-free logs and
effects the candidate library is told to leave out. Each case is a rig scenario derived from
``effect_free`` (config/rig/scenarios.yaml) with two logs -- a warm deep discharge with climbs,
descents, standstills and kick-downs, and a cold drive -- so that every candidate's evidence
appears in at least two operating conditions. Logs come from :func:`rigenergy.rig.make_logs`.
"""

from __future__ import annotations

import copy
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from .config import load_validated
from .ingest import clean_log, read_log, read_manifest

#: Realistic magnitudes of each effect (units of docs/rig.md).
MAGNITUDES = {
    "capacity_fade": 0.12, "resistance_growth": 0.3, "rc_polarisation": 0.5, "resistance_low_soc": 2.0,
    "resistance_temperature": 0.03, "ocv_hysteresis": 0.01, "coulomb_friction": 4.0, "viscous_friction": 0.03,
    "gearbox_idle_loss": 4.0, "torque_converter_slip": 0.15, "auxiliary_load": 1500.0, "grade_error": 0.1,
    "current_sensor_offset": 3.0,
}
PAIRS = [("capacity_fade", "auxiliary_load"), ("resistance_growth", "coulomb_friction"),
         ("rc_polarisation", "current_sensor_offset"), ("resistance_low_soc", "grade_error"),
         ("ocv_hysteresis", "torque_converter_slip"), ("capacity_fade", "resistance_growth")]
#: (effect in the logs, and left out of the candidate library)
LEFT_OUT = ["rc_polarisation", "auxiliary_load", "torque_converter_slip", "resistance_low_soc"]


def _logs(reduced: bool) -> list[dict]:
    rep_deep, rep_cold = (2, 1) if reduced else (4, 3)
    deep = {"id": "ev-deep", "description": "warm deep discharge: climbs, descents, standstills, kick-downs",
            "day": 1, "start_time": "2026-03-02T08:00:00", "ambient_temp_C": 14, "battery_temp_C": 26,
            "start_soc_pct": 34 if reduced else 42, "gaps": [],
            "cycle": {"repeat": rep_deep, "segments": [
                {"speed_kmh": 8.0, "duration_s": 240, "grade_pct": 14.0, "accel_mps2": 0.3},
                {"speed_kmh": 6.0, "duration_s": 100, "grade_pct": -14.0, "accel_mps2": 0.3},
                {"speed_kmh": 0.0, "duration_s": 30, "grade_pct": 0.0, "accel_mps2": 0.4},
                {"speed_kmh": 9.0, "duration_s": 40, "grade_pct": 0.0, "accel_mps2": 0.6},
                {"speed_kmh": 4.0, "duration_s": 20, "grade_pct": 0.0, "accel_mps2": 0.5},
                {"speed_kmh": 0.0, "duration_s": 30, "grade_pct": 0.0, "accel_mps2": 0.7}]}}
    cold = {"id": "ev-cold", "description": "cold drive: accelerations with kick-down, ramps, standstills",
            "day": 2, "start_time": "2026-03-09T07:40:00", "ambient_temp_C": 2, "battery_temp_C": 9,
            "start_soc_pct": 85, "gaps": [],
            "cycle": {"repeat": rep_cold, "segments": [
                {"speed_kmh": 10.0, "duration_s": 45, "grade_pct": 0.0, "accel_mps2": 0.6},
                {"speed_kmh": 5.0, "duration_s": 25, "grade_pct": 0.0, "accel_mps2": 0.5},
                {"speed_kmh": 9.0, "duration_s": 60, "grade_pct": 10.0, "accel_mps2": 0.4},
                {"speed_kmh": 6.0, "duration_s": 60, "grade_pct": -10.0, "accel_mps2": 0.3},
                {"speed_kmh": 0.0, "duration_s": 30, "grade_pct": 0.0, "accel_mps2": 0.7}]}}
    return [deep, cold]


def scenario_file(path: str | Path, cases: dict[str, dict], reduced: bool = False,
                  base_path: str | Path = "config/rig/scenarios.yaml") -> Path:
    """A scenarios file with one scenario per case (name -> effects), derived from ``effect_free``."""
    data = load_validated(base_path, "rig")
    base = data["scenarios"]["effect_free"]
    out = {"format_version": data.get("format_version", 1), "scenarios": {}}
    for name, effects in cases.items():
        sc = copy.deepcopy(base)
        sc["effects"] = {k: float(v) for k, v in effects.items()}
        sc["logs"] = _logs(reduced)
        sc["description"] = f"discrepancy evaluation case {name}"
        out["scenarios"][name] = sc
    path = Path(path)
    path.write_text(yaml.safe_dump(out, sort_keys=False), encoding="utf-8")
    return path


def cases(reduced: bool = False, seeds=(1, 2), free_seeds=tuple(range(101, 109))) -> list[dict]:
    """The evaluation matrix: dicts with name, kind, effects, seed, left_out."""
    out = []
    for eid, m in MAGNITUDES.items():
        for s in seeds:
            out.append({"name": f"single_{eid}_{s}", "kind": "single", "effects": {eid: m}, "seed": s, "left_out": []})
    for a, b in PAIRS:
        for s in seeds:
            out.append({"name": f"pair_{a}+{b}_{s}", "kind": "pair", "effects": {a: MAGNITUDES[a], b: MAGNITUDES[b]},
                        "seed": s, "left_out": []})
    for s in free_seeds:
        out.append({"name": f"free_{s}", "kind": "effect_free", "effects": {}, "seed": s, "left_out": []})
    for eid in LEFT_OUT:
        for s in seeds:
            out.append({"name": f"leftout_{eid}_{s}", "kind": "left_out", "effects": {eid: MAGNITUDES[eid]},
                        "seed": s, "left_out": [eid]})
    return out


def make_case_logs(case: dict, work: str | Path, reduced: bool, vehicles_dir: str | Path = "config/vehicles",
                   base_path: str | Path = "config/rig/scenarios.yaml") -> list[tuple]:
    """(log id, cleaned table, vehicle) of one case's logs."""
    from .rig import make_logs

    work = Path(work) / case["name"]
    work.mkdir(parents=True, exist_ok=True)
    scen = scenario_file(work / "scenarios.yaml", {"case": case["effects"]}, reduced, base_path)
    make_logs("case", case["seed"], work / "raw", truth_path=work / "truth.yaml", scenarios_path=scen,
              vehicles_dir=vehicles_dir)
    out = []
    for e in read_manifest(work / "raw", vehicles_dir):
        from .params import load_vehicle

        vehicle = load_vehicle(e.vehicle_path)
        table, _ = clean_log(read_log(e.file), vehicle)
        out.append((e.id, table, vehicle))
    return out


def run_case(case: dict, work, reduced: bool, settings, vehicles_dir="config/vehicles",
             base_path="config/rig/scenarios.yaml") -> dict:
    from . import discrepancy as dsc

    logs = make_case_logs(case, work, reduced, vehicles_dir, base_path)
    cands = tuple(c for c in settings.candidates if c not in case["left_out"])
    s = dsc.Settings(**{**settings.__dict__, "candidates": cands})
    t0 = time.perf_counter()
    res = dsc.analyse(logs, s)
    return {"case": case, "result": res, "seconds": time.perf_counter() - t0}


def score(runs: list[dict]) -> dict:
    """Confusion matrix, magnitude errors, gap shrink and the issue's target figures."""
    conf: dict[str, dict[str, int]] = {}
    single_ok, single_n, mag_err, shrink = 0, 0, [], []
    free_clean, free_n, pair_ok, pair_n, lo_ok, lo_n = 0, 0, 0, 0, 0, 0
    rows = []
    for run in runs:
        case, res = run["case"], run["result"]
        named = [e["id"] for e in res["effects"]]
        first = named[0] if named else "none"
        true = "+".join(sorted(case["effects"])) or "none"
        row = {"case": case["name"], "kind": case["kind"], "true": case["effects"], "named": named,
               "verdict": res["verdict"], "seconds": round(run["seconds"], 2),
               "fitted": {e["id"]: e["value"] for e in res["effects"]}}
        if case["kind"] == "single":
            conf.setdefault(true, {}).setdefault(first, 0)
            conf[true][first] += 1
            (eid, m), = case["effects"].items()
            single_n += 1
            if first == eid:
                single_ok += 1
                fitted = res["effects"][0]["value"]
                err = abs(fitted - m) / abs(m)
                mag_err.append(err)
                row["magnitude_error"] = err
        if case["kind"] in ("single", "pair") and named:
            shrink.append(res["gap_shrink_pct"])
            row["gap_shrink_pct"] = res["gap_shrink_pct"]
        if case["kind"] == "effect_free":
            free_n += 1
            free_clean += int(not named)
            conf.setdefault("none", {}).setdefault(first, 0)
            conf["none"][first] += 1
        if case["kind"] == "pair":
            pair_n += 1
            pair_ok += int(set(case["effects"]) <= set(named))
        if case["kind"] == "left_out":
            lo_n += 1
            confident_wrong = bool(named) and res["verdict"] != "unexplained_residual" and not any(
                e.get("partial") for e in res["effects"])
            lo_ok += int(not confident_wrong)
            row["confident_wrong"] = confident_wrong
        rows.append(row)
    pct = lambda a, b: 100.0 * a / b if b else None
    targets = {
        "single_named_right_pct": pct(single_ok, single_n), "single_target_pct": 90,
        "magnitude_within_20pct_pct": pct(sum(e <= 0.2 for e in mag_err), len(mag_err)), "magnitude_target_pct": 100,
        "magnitude_error_median": float(np.median(mag_err)) if mag_err else None,
        "gap_shrink_at_least_50_pct": pct(sum(s >= 50 for s in shrink), len(shrink)),
        "gap_shrink_median_pct": float(np.median(shrink)) if shrink else None,
        "effect_free_clean_pct": pct(free_clean, free_n), "effect_free_target_pct": 95,
        "pair_both_named_pct": pct(pair_ok, pair_n), "pair_target_pct": 80,
        "left_out_no_confident_wrong_pct": pct(lo_ok, lo_n), "left_out_target_pct": 80,
        "counts": {"single": single_n, "pair": pair_n, "effect_free": free_n, "left_out": lo_n},
    }
    return {"targets": targets, "confusion": conf, "cases": rows}


def evaluate(settings=None, reduced: bool = False, work: str | Path | None = None, case_list=None,
             vehicles_dir="config/vehicles", base_path="config/rig/scenarios.yaml", progress=None) -> dict:
    """Run the matrix (or ``case_list``) and score it; returns the evaluation record."""
    from . import discrepancy as dsc

    settings = settings or dsc.Settings()
    case_list = case_list if case_list is not None else cases(reduced)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(work or tmp)
        runs = []
        for c in case_list:
            runs.append(run_case(c, work, reduced, settings, vehicles_dir, base_path))
            if progress:
                progress(runs[-1])
    out = score(runs)
    out["seconds"] = time.perf_counter() - t0
    out["settings"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.__dict__.items()}
    out["reduced"] = reduced
    return out
