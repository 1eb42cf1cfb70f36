"""Evaluation of the discrepancy workflow on rig logs with known hidden effects (docs/discrepancy.md).

Cases: every effect of the vocabulary alone at a realistic magnitude, pairs, effect-free logs and
effects the candidate library is told to leave out. Each case is a rig scenario derived from
``effect_free`` (config/rig/scenarios.yaml) with two logs -- a warm deep discharge with climbs,
descents, standstills and kick-downs, and a cold drive -- so that every candidate's evidence
appears in at least two operating conditions. Logs come from :func:`rigenergy.synthetic.rig.make_logs`.

:func:`calibration_stage` and :func:`evaluation_stage` are the jobs of rules
``discrepancy_calibration`` and ``discrepancy_evaluation``.
"""

from __future__ import annotations

import copy
import logging
import multiprocessing
import tempfile
import time
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from rigenergy.io.config import load_validated
from rigenergy.io.files import write_json
from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.study.discrepancy.analysis import analyse, gain_rank
from rigenergy.study.discrepancy.criteria import CRITERIA
from rigenergy.study.discrepancy.record import rounded
from rigenergy.study.discrepancy.settings import Settings, load_calibration
from rigenergy.study.discrepancy.sources import make_source_logs, pybamm_cases, score_pybamm, variant_cases
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.logfile import read_log
from rigenergy.study.ingest.manifest import read_manifest
from rigenergy.synthetic.rig import make_logs

log = logging.getLogger(__name__)

#: Realistic magnitudes of each effect (units of docs/rig.md).
MAGNITUDES = {
    "capacity_fade": 0.12, "resistance_growth": 0.3, "rc_polarisation": 0.5, "resistance_low_soc": 2.0,
    "resistance_temperature": 0.03, "ocv_hysteresis": 0.01, "coulomb_friction": 4.0, "viscous_friction": 0.03,
    "gearbox_idle_loss": 4.0, "torque_converter_slip": 0.15, "auxiliary_load": 1500.0, "grade_error": 0.1,
    "current_sensor_offset": 3.0,
    # --- battery / sensor side
    "voltage_sensor_gain": 0.012,
    # --- drive side. lockup_slip is variant-only (the own rig's
    # dynamic kernel has no slipping lockup clutch) and so is gearbox_idle_loss_power's evaluation:
    # the own rig's idle loss has k = 1 or 2 only, the closed-clutch twins of gearbox_idle_loss and
    # of the pump's viscous_friction (seed 7, k = 2: viscous_friction 0.0245 named, gains 3.223 vs
    # 3.173 after the exponent's penalty): sources.VARIANT_SINGLES
    "grade_bias": 1.0,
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
    work = Path(work) / case["name"]
    work.mkdir(parents=True, exist_ok=True)
    scen = scenario_file(work / "scenarios.yaml", {"case": case["effects"]}, reduced, base_path)
    make_logs("case", case["seed"], work / "raw", truth_path=work / "truth.yaml", scenarios_path=scen,
              vehicles_dir=vehicles_dir)
    out = []
    for e in read_manifest(work / "raw", vehicles_dir):
        vehicle = load_vehicle(e.vehicle_path)
        table, _ = clean_log(read_log(e.file), vehicle)
        out.append((e.id, table, vehicle))
    return out


def run_case(case: dict, work, reduced: bool, settings, vehicles_dir="config/vehicles",
             base_path="config/rig/scenarios.yaml") -> dict:
    """One case: its logs made (own rig, or ``case["rig"]`` = variant / pybamm,
    :mod:`rigenergy.study.discrepancy.sources`) and analysed with the case's left-out effects out
    of the candidates."""
    if case.get("rig", "own") == "own":
        logs = make_case_logs(case, work, reduced, vehicles_dir, base_path)
    else:
        logs = make_source_logs(case, work, vehicles_dir)
    cands = tuple(c for c in settings.candidates if c not in case["left_out"])
    s = replace(settings, candidates=cands)
    t0 = time.perf_counter()
    res = analyse(logs, s)
    return {"case": case, "result": res, "seconds": time.perf_counter() - t0}


def score(runs: list[dict]) -> dict:
    """Confusion matrix, magnitude errors, gap shrink and the figures of the acceptance criteria
    (:data:`rigenergy.study.discrepancy.criteria.CRITERIA`)."""
    conf: dict[str, dict[str, int]] = {}
    single_ok, single_n, mag_err, shrink, shrink_raw = 0, 0, [], [], []
    free_clean, free_n, pair_ok, pair_n, lo_ok, lo_n, lo_unexplained = 0, 0, 0, 0, 0, 0, 0
    pair_err = []
    rows = []
    for run in runs:
        case, res = run["case"], run["result"]
        named = [e["id"] for e in res["effects"]]
        first = named[0] if named else "none"
        true = "+".join(sorted(case["effects"])) or "none"
        row = {"case": case["name"], "kind": case["kind"], "true": case["effects"], "named": named,
               "verdict": res["verdict"], "seconds": round(run["seconds"], 2),
               "fitted": {e["id"]: e["value"] for e in res["effects"]},
               "heldout_gain": {e["id"]: e["heldout_gain"] for e in res["effects"]},
               "rejected": [(r["id"], r["reason"]) for r in res.get("rejected", [])]}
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
            shrink_raw.append(res["gap_shrink_above_noise_pct"])
            row["gap_shrink_pct"] = res["gap_shrink_pct"]
            row["gap_shrink_above_noise_pct"] = res["gap_shrink_above_noise_pct"]
        if case["kind"] == "effect_free":
            free_n += 1
            free_clean += int(not named)
            conf.setdefault("none", {}).setdefault(first, 0)
            conf["none"][first] += 1
        if case["kind"] == "pair":
            pair_n += 1
            pair_ok += int(set(case["effects"]) <= set(named))
            fitted = {e["id"]: e["value"] for e in res["effects"]}
            row["magnitude_error"] = {eid: abs(fitted[eid] - m) / abs(m) for eid, m in case["effects"].items()
                                      if eid in fitted}
            pair_err += list(row["magnitude_error"].values())
        if case["kind"] == "left_out":
            lo_n += 1
            lo_unexplained += int(res["verdict"] == "unexplained_residual" and not any(
                not e.get("partial") for e in res["effects"]))
            confident_wrong = bool(named) and res["verdict"] != "unexplained_residual" and not any(
                e.get("partial") for e in res["effects"])
            lo_ok += int(not confident_wrong)
            row["confident_wrong"] = confident_wrong
        rows.append(row)
    pct = lambda a, b: 100.0 * a / b if b else None
    goal = {key: target for key, _, _, target in CRITERIA}
    targets = {
        "single_named_right_pct": pct(single_ok, single_n), "single_target_pct": goal["single_named_right_pct"],
        "magnitude_within_20pct_pct": pct(sum(e <= 0.2 for e in mag_err), len(mag_err)), "magnitude_target_pct": goal["magnitude_within_20pct_pct"],
        "magnitude_error_median": float(np.median(mag_err)) if mag_err else None,
        "gap_shrink_at_least_50_pct": pct(sum(s >= 50 for s in shrink), len(shrink)),
        "gap_shrink_median_pct": float(np.median(shrink)) if shrink else None,
        # the RMS above the noise alone (no effect-free floor), for comparison
        "gap_shrink_above_noise_median_pct": float(np.median(shrink_raw)) if shrink_raw else None,
        "gap_shrink_above_noise_min_pct": float(np.min(shrink_raw)) if shrink_raw else None,
        "effect_free_clean_pct": pct(free_clean, free_n), "effect_free_target_pct": goal["effect_free_clean_pct"],
        "pair_both_named_pct": pct(pair_ok, pair_n), "pair_target_pct": goal["pair_both_named_pct"],
        # beyond the criteria: the magnitudes of the named true effects of pairs (joint fit)
        "pair_magnitude_within_20pct_pct": pct(sum(e <= 0.2 for e in pair_err), len(pair_err)),
        "pair_magnitude_error_median": float(np.median(pair_err)) if pair_err else None,
        "left_out_no_confident_wrong_pct": pct(lo_ok, lo_n), "left_out_target_pct": goal["left_out_no_confident_wrong_pct"],
        # issue 13's stricter reading: the verdict is unexplained_residual and nothing is named with confidence
        "left_out_unexplained_pct": pct(lo_unexplained, lo_n),
        "counts": {"single": single_n, "pair": pair_n, "effect_free": free_n, "left_out": lo_n},
    }
    return {"targets": targets, "confusion": conf, "cases": rows}


RIGS = ("own", "variant", "pybamm")


def score_by_rig(runs: list[dict]) -> dict:
    """:func:`score` of the own rig's cases at the top level (``targets``, ``confusion``, ``cases``:
    the keys the report and figure read), and every rig apart under ``rigs.<rig>`` (``own``,
    ``variant``: the same keys; ``pybamm``: :func:`~rigenergy.study.discrepancy.sources.score_pybamm`)
    with its ``seconds`` of analysis."""
    by = {r: [run for run in runs if run["case"].get("rig", "own") == r] for r in RIGS}
    out = score(by["own"]) if by["own"] else {"targets": {}, "confusion": {}, "cases": []}
    out["rigs"] = {}
    for rig, rs in by.items():
        if rs:
            sc = score_pybamm(rs) if rig == "pybamm" else score(rs)
            sc["seconds"] = round(sum(r["seconds"] for r in rs), 2)
            out["rigs"][rig] = sc
    return out


def all_cases(reduced: bool = False, rigs=RIGS) -> list[dict]:
    """The whole matrix: the own rig's :func:`cases`, the variant rig's and PyBaMM's (when installed)."""
    out = cases(reduced) if "own" in rigs else []
    if "variant" in rigs:
        out += variant_cases(seeds=(1,) if reduced else (1, 2))
    if "pybamm" in rigs:
        try:
            import pybamm  # noqa: F401 - optional: rigenergy[validation]
        except ImportError:
            log.warning("PyBaMM is not installed (pip install rigenergy[validation]): no PyBaMM cases")
        else:
            out += pybamm_cases()
    return out


def run_cases(case_list, work, reduced, settings, vehicles_dir, base_path, workers: int = 1, progress=None):
    """run_case over ``case_list`` (in order), in ``workers`` processes."""
    runs = []
    if workers <= 1:
        for c in case_list:
            runs.append(run_case(c, work, reduced, settings, vehicles_dir, base_path))
            if progress:
                progress(runs[-1])
        return runs
    # spawn, not fork: the parent may already run numba's OpenMP threads (fork is unsafe then)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futs = [pool.submit(run_case, c, work, reduced, settings, vehicles_dir, base_path) for c in case_list]
        for f in futs:
            runs.append(f.result())
            if progress:
                progress(runs[-1])
    return runs


def evaluate(settings=None, reduced: bool = False, work: str | Path | None = None, case_list=None,
             vehicles_dir="config/vehicles", base_path="config/rig/scenarios.yaml", progress=None,
             workers: int = 1) -> dict:
    """Run the matrix (or ``case_list``) and score it; returns the evaluation record."""
    settings = settings or Settings()
    case_list = case_list if case_list is not None else cases(reduced)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        runs = run_cases(case_list, Path(work or tmp), reduced, settings, vehicles_dir, base_path, workers, progress)
    out = score_by_rig(runs)
    out["seconds"] = time.perf_counter() - t0
    out["settings"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.__dict__.items()}
    out["reduced"] = reduced
    return out


#: Effect-free seeds of the calibration (apart from the evaluation's effect-free seeds 101-108, so
#: the evaluation's false-alarm rate is measured on logs the calibration never saw).
CALIBRATION_SEEDS = tuple(range(1001, 1013))


def calibrate(settings=None, seeds=CALIBRATION_SEEDS, reduced: bool = False, work: str | Path | None = None,
              vehicles_dir="config/vehicles", base_path="config/rig/scenarios.yaml", workers: int = 1,
              margin_factor: float = 2.0, threshold_factor: float = 1.25) -> dict:
    """Calibrate the discrepancy search on effect-free rig logs (docs/discrepancy.md).

    Every seed's logs are analysed with margin 0 and one round: the best candidate's held-out gain
    is what noise and the model's own error can gain without any missing effect. Returns the record
    with ``settings`` = the values :meth:`rigenergy.study.discrepancy.settings.Settings.calibrated` uses:

    - ``margin`` = max(configured margin, ``margin_factor`` x the largest effect-free gain);
    - ``residual_threshold[signal]`` = max(configured, ``threshold_factor`` x the largest
      effect-free excess rms^2/noise^2 - 1 of the signal over seeds and logs);
    - ``excess_floor[signal]`` = the largest effect-free excess (>= 0): a residual below it cannot be
      told from an effect-free log, so gaps are measured above it.
    """
    settings = settings or Settings()
    probe = replace(settings, margin=0.0, max_effects=1)
    case_list = [{"name": f"calibration_{s}", "kind": "effect_free", "effects": {}, "seed": int(s), "left_out": []}
                 for s in seeds]
    if not case_list:
        raise ValueError("discrepancy calibration: `seeds` is empty; expected at least one effect-free seed")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        runs = run_cases(case_list, Path(work or tmp), reduced, probe, vehicles_dir, base_path, workers)
    per_seed, excess = [], {}
    for run in runs:
        res = run["result"]
        best = min(res["candidates_scored"][0], key=gain_rank)  # ties broken the same way on every run
        per_seed.append({"seed": run["case"]["seed"], "best_candidate": best["id"], "gain": best["gain"],
                         "excess": {lid: {sig: v["excess_before"] for sig, v in lf["signals"].items()}
                                    for lid, lf in res["logs"].items()}})
        for lf in res["logs"].values():
            for sig, v in lf["signals"].items():
                excess.setdefault(sig, []).append(v["excess_before"])
    max_gain = max(p["gain"] for p in per_seed)
    stats = {sig: {"median": float(np.median(v)), "max": float(np.max(v)), "n": len(v)} for sig, v in excess.items()}
    derived = {
        "margin": max(settings.margin, margin_factor * max_gain),
        "residual_threshold": {sig: max(settings.residual_threshold.get(sig, 1.0), threshold_factor * st["max"])
                               for sig, st in stats.items()},
        "excess_floor": {sig: max(st["max"], 0.0) for sig, st in stats.items()},
    }
    return {"seeds": [int(s) for s in seeds], "reduced": reduced, "largest_gain": max_gain,
            "margin_factor": margin_factor, "threshold_factor": threshold_factor,
            "configured": {"margin": settings.margin, "residual_threshold": dict(settings.residual_threshold)},
            "excess": stats, "per_seed": per_seed, "settings": derived,
            "seconds": time.perf_counter() - t0}


def calibration_stage(settings: Mapping | None, calibration: Mapping, out_path: str | Path,
                      base_path: str | Path = "config/rig/scenarios.yaml", vehicles_dir="config/vehicles",
                      workers: int = 1) -> dict:
    """Rule discrepancy_calibration: :func:`calibrate` with the config's ``discrepancy`` settings
    and its ``calibration`` block (seeds, margin_factor, threshold_factor); writes the record."""
    c = calibrate(Settings.from_mapping(settings), seeds=calibration["seeds"], base_path=base_path,
                  vehicles_dir=vehicles_dir, workers=workers, margin_factor=calibration["margin_factor"],
                  threshold_factor=calibration["threshold_factor"])
    c["seconds"] = round(c["seconds"], 1)
    write_json(out_path, rounded(c))
    return c


def evaluation_stage(settings: Mapping | None, calibration_path: str | Path | None, out_path: str | Path,
                     base_path: str | Path = "config/rig/scenarios.yaml", workers: int = 1) -> dict:
    """Rule discrepancy_evaluation: the full matrix with the calibrated settings; writes the record
    (every case's named effects go to the log as it finishes)."""
    s = Settings.from_mapping(settings).calibrated(load_calibration(calibration_path))
    ev = evaluate(s, reduced=False, base_path=base_path, workers=workers, case_list=all_cases(False),
                  progress=lambda r: log.info("%s: %s", r["case"]["name"], [e["id"] for e in r["result"]["effects"]]))
    write_json(out_path, rounded(ev))
    return ev
