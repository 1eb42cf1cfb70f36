"""Coverage of the transmission estimate's 95 % intervals (issue 13): the estimation run on logs of
known truth, and how often each interval holds the true value.

Two rigs, each with ``seeds`` cases whose true J, T_c and nu are drawn uniformly in the configured
ranges (every draw and every log's noise seeded from ``estimation.coverage.seed``):

- ``own``: this project's virtual rig (:func:`rigenergy.synthetic.rig.make_logs`), the configured
  scenario's fit log alone with the drawn transmission as its truth;
- ``variant``: the structurally different variant rig (:mod:`rigenergy.synthetic.variant`, its
  effect-free ``va-deep`` log).

Each log goes through the pipeline's own ingest (read + clean) and :func:`estimate_transmission`
(SLSQP from the configured starts, no maps). Every interval method of
:data:`~rigenergy.study.estimation.uncertainty.MODEL_ERROR_METHODS` is scored on the same cases, so
the choice of ``estimation.model_error`` rests on a measurement. The truth is the evaluation's own
draw: nothing reads ``data/rig_truth/``. Output keys: docs/outputs.md (``results/estimation/coverage.json``).
"""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from rigenergy.io.config import read_yaml
from rigenergy.io.files import write_json
from rigenergy.progress import progress
from rigenergy.study.estimation.settings import PARAMETERS, CoverageSettings, EstimationSettings
from rigenergy.study.estimation.transmission import estimate_transmission, transmission_data
from rigenergy.study.estimation.uncertainty import MODEL_ERROR_METHODS
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.logfile import read_log
from rigenergy.study.ingest.manifest import read_manifest

#: The truth keys of the own rig's scenario (dotted vehicle names) per estimated parameter.
RIG_KEYS = ("driveline.transmission.inertia_kgm2", "driveline.transmission.coulomb_friction_Nm",
            "driveline.transmission.viscous_friction_Nms")
#: The variant rig's log the cases use (its effect-free drive with launches and kick-downs).
VARIANT_LOG = "va-deep"


def _own_log(truth, seed: int, cs: CoverageSettings, scenarios_path, vehicles_dir, tmp: Path) -> Path:
    """The own rig's fit log with ``truth`` (J, T_c, nu): a one-scenario, one-log copy of the scenarios file."""
    from rigenergy.synthetic.rig import make_logs

    doc = read_yaml(scenarios_path)
    spec = copy.deepcopy(doc["scenarios"][cs.scenario])
    spec["truth"] = {**spec.get("truth", {}), **dict(zip(RIG_KEYS, (float(v) for v in truth)))}
    spec["logs"] = [lg for lg in spec["logs"] if lg["id"] == cs.own_log]
    if not spec["logs"]:
        from rigenergy.errors import ConfigError

        raise ConfigError(scenarios_path, f"no log {cs.own_log!r} in scenario {cs.scenario!r}", key="own_log")
    path = tmp / "scenarios.yaml"
    path.write_text(yaml.safe_dump({**{k: v for k, v in doc.items() if k != "scenarios"},
                                    "scenarios": {"coverage": spec}}), encoding="utf-8")
    make_logs("coverage", seed, tmp / "raw", tmp / "truth.yaml", scenarios_path=path, vehicles_dir=vehicles_dir)
    return tmp / "raw"


def _variant_log(truth, seed: int, vehicles_dir, tmp: Path) -> Path:
    from rigenergy.synthetic.variant import VariantTruth, make_variant_logs

    j, c, nu = (float(v) for v in truth)
    make_variant_logs(VariantTruth(inertia_kgm2=j, coulomb_friction_Nm=c, viscous_friction_Nms=nu), seed, tmp / "raw",
                      logs=(VARIANT_LOG,), vehicles_dir=vehicles_dir)
    return tmp / "raw"


def run_case(rig: str, truth, seed: int, cs: CoverageSettings, st: EstimationSettings,
             scenarios_path, vehicles_dir) -> dict:
    """One case: the log of ``rig`` with ``truth``, ingested and estimated; every method's interval scored."""
    with tempfile.TemporaryDirectory(prefix="rigenergy-coverage-") as d:
        tmp = Path(d)
        raw = (_own_log(truth, seed, cs, scenarios_path, vehicles_dir, tmp) if rig == "own"
               else _variant_log(truth, seed, vehicles_dir, tmp))
        e = read_manifest(raw, vehicles_dir)[0]
        table, _ = clean_log(read_log(e.file), e.vehicle)
        data = transmission_data(table, e.vehicle, e.id, st.min_interval_samples, st.closing_samples)
    r = estimate_transmission([data], e.vehicle, st, maps=False)
    est = np.array([r["estimate"][k] for k in PARAMETERS])
    truth = np.asarray(truth, dtype=float)
    hw = r["uncertainty"]["half_width_95"]
    covered = {m: [bool(h is not None and abs(x - t) <= h) for x, t, h in zip(est, truth, hw[m])] for m in hw}
    return {"rig": rig, "seed": int(seed), "log": e.id, "truth": dict(zip(PARAMETERS, truth.tolist())),
            "estimate": dict(zip(PARAMETERS, est.tolist())), "half_width_95": hw, "covered": covered,
            "lack_of_fit_factor": r["uncertainty"]["lack_of_fit_factor"], "n_samples": r["n_samples"],
            "intervals": r["uncertainty"]["intervals"]}


def cases(cs: CoverageSettings) -> list[tuple[str, np.ndarray, int]]:
    """(rig, truth (3,), log seed) of every case, all drawn from ``cs.seed``."""
    out = []
    for i, rig in enumerate(cs.rigs):
        rng = np.random.default_rng(np.random.SeedSequence([int(cs.seed), i]))
        for _ in range(cs.seeds):
            truth = np.array([rng.uniform(lo, hi) for lo, hi in cs.ranges])
            out.append((rig, truth, int(rng.integers(1, 2**31 - 1))))
    return out


def summarise(rows: list[dict], method: str) -> dict:
    """Per parameter over ``rows`` (one rig): cases, covered, coverage_pct, mean_error (signed,
    relative to the truth), mean_abs_error and max_abs_error (relative), within_10_pct and
    within_25_pct (cases whose |error| is at most 10 % / 25 % of the truth: issue 13's recovery
    goals), mean_half_width (relative to the truth) for the intervals of ``method``."""
    out = {}
    for i, k in enumerate(PARAMETERS):
        t = np.array([r["truth"][k] for r in rows])
        x = np.array([r["estimate"][k] for r in rows])
        h = np.array([np.nan if r["half_width_95"][method][i] is None else r["half_width_95"][method][i] for r in rows])
        cov = sum(r["covered"][method][i] for r in rows)
        rel = (x - t) / t
        out[k] = {"cases": len(rows), "covered": int(cov), "coverage_pct": 100.0 * cov / max(len(rows), 1),
                  "mean_error": float(np.mean(rel)), "mean_abs_error": float(np.mean(np.abs(rel))),
                  "max_abs_error": float(np.max(np.abs(rel))), "within_10_pct": int(np.sum(np.abs(rel) <= 0.10)),
                  "within_25_pct": int(np.sum(np.abs(rel) <= 0.25)), "mean_half_width": float(np.nanmean(h / t))}
    return out


def coverage(settings: Mapping[str, Any] | None, out_json, scenarios_path="config/rig/scenarios.yaml",
             vehicles_dir="config/vehicles") -> dict:
    """Rule ``estimation_coverage``: ``settings`` = config['estimation'] (its ``coverage`` block and
    the estimation settings; the cases always use SLSQP alone, the Table 4.1 comparison adds nothing
    here). Writes ``out_json`` and returns it."""
    settings = dict(settings or {})
    cs = CoverageSettings.from_mapping(settings.get("coverage"))
    st = EstimationSettings.from_mapping({**settings, "methods": ["slsqp"]})
    rows = []
    todo = cases(cs)
    with progress(total=len(todo), desc="coverage cases", unit="case") as bar:
        for rig, truth, seed in todo:
            rows.append(run_case(rig, truth, seed, cs, st, scenarios_path, vehicles_dir))
            bar.update()
    rigs = {}
    for rig in cs.rigs:
        sel = [r for r in rows if r["rig"] == rig]
        per = summarise(sel, st.model_error)
        rigs[rig] = {"parameters": per, "cases": len(sel),
                     "coverage_pct": 100.0 * sum(v["covered"] for v in per.values()) / max(3 * len(sel), 1),
                     "methods": {m: summarise(sel, m) for m in MODEL_ERROR_METHODS}}
    out = {"model_error": st.model_error, "goal_coverage_pct": 90.0, "seeds": cs.seeds, "seed": cs.seed,
           "ranges": dict(zip(PARAMETERS, [list(r) for r in cs.ranges])), "rigs": rigs, "cases": rows}
    write_json(out_json, out)
    return out
