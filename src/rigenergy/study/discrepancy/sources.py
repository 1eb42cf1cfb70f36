"""Evaluation cases on data whose physics this project's model does not share (docs/discrepancy.md,
"Evaluation on independent data"): the variant rig (:mod:`rigenergy.synthetic.variant`) and PyBaMM
(:mod:`rigenergy.synthetic.pybamm_source`, optional). Each case is a dict like the own rig's
(:func:`rigenergy.study.discrepancy.evaluation.cases`) with ``rig`` = ``variant`` or ``pybamm``;
``effects`` are what a right answer names (ids of the vocabulary, magnitudes in its units), and
``variant`` holds the variant rig's truth beyond the vocabulary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.logfile import read_log
from rigenergy.study.ingest.manifest import read_manifest

#: Single effects on the variant rig: (name, effects a right answer names, variant truth). The
#: turbine-shaft friction T is, by this project's definitions, a gearbox idle loss P0 = T w at the
#: gearbox input (m = T W per rad/s); the RC pair has a 35 s time constant, not the model's 60 s.
VARIANT_SINGLES = [
    ("capacity_fade", {"capacity_fade": 0.12}, {}),
    ("resistance_growth", {"resistance_growth": 0.3}, {}),
    ("rc_polarisation_35s", {"rc_polarisation": 0.5}, {}),
    ("auxiliary_load", {"auxiliary_load": 1500.0}, {}),
    ("current_sensor_offset", {"current_sensor_offset": 3.0}, {}),
    ("coulomb_friction_pump", {"coulomb_friction": 4.0}, {}),
    ("turbine_friction", {"gearbox_idle_loss": 5.0}, {"turbine_friction_Nm": 5.0}),
    ("grade_error", {"grade_error": 0.1}, {}),
    # --- battery / sensor side: the voltage-sensor gain is in the vocabulary now
    ("voltage_sensor_gain", {"voltage_sensor_gain": 0.012}, {"voltage_gain": 0.012}),
    # --- drive side: an additive grade-sensor bias; a churning
    # gearbox loss P0 = m w_ref (w / w_ref)^1.5 (k = 1.5: neither a friction torque, k = 1, nor a
    # torque proportional to speed, k = 2, which with the clutch closed is the pump shaft's
    # viscous_friction: docs/discrepancy.md); an engaged lockup clutch slipping 3 %
    ("grade_bias", {"grade_bias": 1.0}, {"grade_bias_pct": 1.0}),
    ("gearbox_idle_loss_power_k1.5", {"gearbox_idle_loss_power": 5.0}, {"idle_loss_power": (5.0, 1.5)}),
    ("lockup_slip", {"lockup_slip": 0.03}, {}),
]
VARIANT_PAIRS = [("capacity_fade+auxiliary_load", {"capacity_fade": 0.12, "auxiliary_load": 1500.0}, {}),
                 ("resistance_growth+coulomb_friction", {"resistance_growth": 0.3, "coulomb_friction": 4.0}, {})]
#: Outside the vocabulary: the right answer is ``unexplained_residual`` (names the signal and region).
#: ``butler_volmer``: a charge-transfer overpotential eta = (2RT/F) asinh(i_cell / (2 i0)) with i0 = 60 A per
#: cell (about half the cell's table resistance at low current, 12 V at 400 A): no candidate has its shape;
#: ``brake_drag_above_9kmh``: a brake that drags only above 9 km/h (about 12 N m at the motor): no candidate
#: has a step in speed.
VARIANT_OUT = [  # --- battery side
               ("butler_volmer", {"bv_exchange_A": 60.0}),
               # --- drive side
               ("brake_drag_above_9kmh", {"brake_drag_N": 1000.0, "brake_drag_above_kmh": 9.0})]
#: Effects the variant rig applies through the plant or the logger (the rest of ``effects`` are
#: translated by :func:`_truth`).
_PLANT = ("capacity_fade", "resistance_growth", "rc_polarisation", "auxiliary_load", "current_sensor_offset",
          "coulomb_friction", "viscous_friction", "grade_error", "lockup_slip")


def variant_cases(seeds=(1, 2), free_seeds=(101, 102, 103, 104), bench: bool = True) -> list[dict]:
    """The variant rig's part of the matrix: singles and pairs (each seed), effect-free seeds, the
    out-of-vocabulary effects, and (``bench``) capacity fade seen with a cycler bench log added."""
    out = []
    for name, eff, extra in VARIANT_SINGLES:
        for s in seeds:
            out.append({"name": f"variant_single_{name}_{s}", "kind": "single", "effects": eff, "seed": s,
                        "left_out": [], "rig": "variant", "variant": extra})
    for name, eff, extra in VARIANT_PAIRS:
        for s in seeds:
            out.append({"name": f"variant_pair_{name}_{s}", "kind": "pair", "effects": eff, "seed": s,
                        "left_out": [], "rig": "variant", "variant": extra})
    for s in free_seeds:
        out.append({"name": f"variant_free_{s}", "kind": "effect_free", "effects": {}, "seed": s, "left_out": [],
                    "rig": "variant", "variant": {}})
    for name, extra in VARIANT_OUT:
        for s in seeds:
            out.append({"name": f"variant_outside_{name}_{s}", "kind": "left_out", "effects": {name: 1.0},
                        "seed": s, "left_out": [], "outside": True, "rig": "variant", "variant": extra})
    for s in seeds:  # effect-free with a cold drive at -8 degC: the BMS's charge derating binds
        out.append({"name": f"variant_free_cold_derating_{s}", "kind": "effect_free", "effects": {}, "seed": 300 + s,
                    "left_out": [], "rig": "variant", "variant": {}, "logs": ["va-deep", "va-frozen"]})
    if bench:
        for s in seeds:
            out.append({"name": f"variant_bench_capacity_fade_{s}", "kind": "single", "effects": {"capacity_fade": 0.12},
                        "seed": s, "left_out": [], "rig": "variant", "variant": {},
                        "logs": ["va-deep", "va-cold", "va-bench"]})
            out.append({"name": f"variant_bench_free_{s}", "kind": "effect_free", "effects": {}, "seed": 200 + s,
                        "left_out": [], "rig": "variant", "variant": {}, "logs": ["va-deep", "va-cold", "va-bench"]})
    return out


def pybamm_cases(seeds=(1,)) -> list[dict]:
    """PyBaMM bench logs (Prada2013 LFP): fresh (a right answer names nothing with confidence) and
    aged (15 % less active material, slower kinetics: capacity and resistance families)."""
    out = []
    for s in seeds:
        out.append({"name": f"pybamm_fresh_{s}", "kind": "pybamm", "effects": {}, "seed": s, "left_out": [],
                    "rig": "pybamm", "aged": False})
        out.append({"name": f"pybamm_aged_{s}", "kind": "pybamm", "effects": {"capacity_fade": None}, "seed": s,
                    "left_out": [], "rig": "pybamm", "aged": True})
    return out


def _truth(case: dict):
    from rigenergy.synthetic.variant import VariantTruth

    eff = {k: v for k, v in case["effects"].items() if k in _PLANT}
    return VariantTruth(effects=eff, **case.get("variant", {}))


def _cleaned(raw: Path, vehicles_dir) -> list[tuple]:
    out = []
    for e in read_manifest(raw, vehicles_dir):
        vehicle = load_vehicle(e.vehicle_path)
        table, _ = clean_log(read_log(e.file), vehicle)
        out.append((e.id, table, vehicle, e.source))
    return out


def make_source_logs(case: dict, work: str | Path, vehicles_dir="config/vehicles") -> list[tuple]:
    """(log id, cleaned table, vehicle, source) of a variant or PyBaMM case."""
    from rigenergy.synthetic import variant

    work = Path(work) / case["name"]
    raw = work / "raw"
    if case["rig"] == "variant":
        variant.make_variant_logs(_truth(case), case["seed"], raw, logs=tuple(case.get("logs", ("va-deep", "va-cold"))),
                                  vehicles_dir=vehicles_dir)
        return _cleaned(raw, vehicles_dir)
    from rigenergy.synthetic.pybamm_source import make_pybamm_logs

    vehicle = load_vehicle(Path(vehicles_dir) / "test_vehicle.yaml")
    profiles = {}
    for lid, d in (("pb-deep", variant.LOGS["va-deep"]), ("pb-cold", variant.LOGS["va-cold"])):
        sig = variant.drive_signals(vehicle, variant.VariantTruth(), d["segments"], max(d["repeat"] - 2, 1),
                                    d["soc0"], d["temp0"], d["amb"])
        step = int(round(0.1 / variant.DT_S))
        cur = sig["i"][::step]
        profiles[lid] = (np.arange(len(cur)) * 0.1, cur)
    make_pybamm_logs(raw, profiles, vehicle, aged=case["aged"], seed=case["seed"], soc0=80.0)
    return _cleaned(raw, vehicles_dir)


def score_pybamm(runs: list[dict]) -> dict:
    """PyBaMM cases: no confident name on the fresh cell; on the aged cell the named families."""
    rows, ok = [], 0
    for run in runs:
        case, res = run["case"], run["result"]
        named = [e["id"] for e in res["effects"]]
        confident = [e["id"] for e in res["effects"] if not e.get("partial")] if res["verdict"] != "unexplained_residual" else []
        right = (not confident) if not case["aged"] else set(confident) <= {"capacity_fade", "resistance_growth",
                                                                             "rc_polarisation"}
        ok += int(right)
        rows.append({"case": case["name"], "aged": case["aged"], "named": named, "verdict": res["verdict"],
                     "confident_names": confident, "no_wrong_confident_name": right,
                     "fitted": {e["id"]: e["value"] for e in res["effects"]},
                     "rejected": [(r["id"], r["reason"]) for r in res.get("rejected", [])],
                     "seconds": round(run["seconds"], 2)})
    return {"targets": {"no_wrong_confident_name_pct": 100.0 * ok / len(runs) if runs else None,
                        "counts": {"pybamm": len(runs)}}, "cases": rows}
