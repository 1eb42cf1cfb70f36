"""The discrepancy workflow on rig logs with known hidden effects (a reduced evaluation matrix),
on the shipped logs (scored against data/rig_truth/shipped.yaml, read here only) and the model patch."""

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml

from rigenergy import discrepancy as dsc
from rigenergy import discrepancy_eval as ev
from rigenergy.cycle import load_cycle
from rigenergy.params import load_vehicle
from rigenergy.qss import simulate_qss

ROOT = Path(__file__).resolve().parents[1]


def _reduced_cases():
    singles = [{"name": f"single_{e}", "kind": "single", "effects": {e: m}, "seed": 7, "left_out": []}
               for e, m in ev.MAGNITUDES.items()]
    free = [{"name": f"free_{s}", "kind": "effect_free", "effects": {}, "seed": s, "left_out": []} for s in (201, 202, 203, 204)]
    pairs = [{"name": f"pair_{a}+{b}", "kind": "pair", "effects": {a: ev.MAGNITUDES[a], b: ev.MAGNITUDES[b]},
              "seed": 8, "left_out": []} for a, b in ev.PAIRS[:3]]
    left = [{"name": f"leftout_{e}", "kind": "left_out", "effects": {e: ev.MAGNITUDES[e]}, "seed": 9, "left_out": [e]}
            for e in ("rc_polarisation", "torque_converter_slip")]
    return singles + free + pairs + left


def _run(case, work):
    return ev.run_case(case, work, True, dsc.Settings(), vehicles_dir=ROOT / "config/vehicles",
                       base_path=ROOT / "config/rig/scenarios.yaml")


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    work = tmp_path_factory.mktemp("dsc_eval")
    cases = _reduced_cases()
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(_run, cases, [work] * len(cases)))
    return ev.score(runs)


def test_reduced_matrix_meets_the_targets(evaluation):
    t = evaluation["targets"]
    print(yaml.safe_dump(t))
    assert t["single_named_right_pct"] >= 90
    assert t["magnitude_within_20pct_pct"] >= 90
    assert t["gap_shrink_at_least_50_pct"] >= 80
    assert t["effect_free_clean_pct"] >= 95
    assert t["pair_both_named_pct"] >= 66
    assert t["left_out_no_confident_wrong_pct"] >= 50


def test_effect_free_logs_say_no_missing_effect(evaluation):
    free = [c for c in evaluation["cases"] if c["kind"] == "effect_free"]
    assert free and all(c["named"] == [] and c["verdict"] == "no_missing_effect" for c in free)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    truth = yaml.safe_load((ROOT / "data/rig_truth/shipped.yaml").read_text())
    out = tmp_path_factory.mktemp("dsc_shipped")
    # the estimation stage's job (it recovers these within a few per cent); the truth stands in here
    tp = truth["truth_parameters"]
    est = out / "transmission.json"
    import json
    est.write_text(json.dumps({"estimate": {"inertia_kgm2": tp["driveline.transmission.inertia_kgm2"],
                                            "coulomb_friction_Nm": tp["driveline.transmission.coulomb_friction_Nm"],
                                            "viscous_friction_Nms_per_rad": tp["driveline.transmission.viscous_friction_Nms"]}}))
    f = dsc.run_raw(ROOT / "data/raw", out, ROOT / "config/vehicles", dsc.Settings(), transmission_path=est, figures=True)
    return f, truth, out


def test_shipped_logs_name_the_hidden_effects(shipped):
    f, truth, out = shipped
    named = {e["id"]: e["value"] for e in f["effects"]}
    assert set(named) == set(truth["effects"])
    for eid, e in truth["effects"].items():
        assert named[eid] == pytest.approx(e["magnitude"], rel=0.2)
    assert f["verdict"] == "explained"
    assert set(f["logs"]) == set(truth["logs"])
    for lid, lf in f["logs"].items():
        assert {"signals", "effects", "verdict"} <= set(lf)
        v = lf["signals"]["voltage"]
        assert v["rms_after"] < 0.5 * v["rms_before"]
    assert (out / "findings.json").is_file() and (out / "figures/discrepancy_waterfall.png").is_file()


def test_model_patch_changes_downstream_results(shipped):
    f, truth, out = shipped
    patch = yaml.safe_load((out / "model_patch.yaml").read_text())
    assert patch["overrides"]["battery.resistance_scale"] > 1.2
    vehicle = load_vehicle(ROOT / "config/vehicles/test_vehicle.yaml")
    patched = dsc.apply_patch(vehicle, out / "model_patch.yaml")
    cyc = load_cycle(ROOT / "config/cycles/slope_route.yaml")
    e0 = simulate_qss(vehicle, cyc).energy_J("battery_power_W")
    e1 = simulate_qss(patched, cyc).energy_J("battery_power_W")
    assert e1 > e0 * 1.01  # the aux load and the resistance add energy
    assert patched.battery.capacity_Ah < vehicle.battery.capacity_Ah


def test_noise_estimate_from_differences():
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(0, 0.001, 5000)) + rng.normal(0, 0.3, 5000)
    assert dsc.noise_rms(x) == pytest.approx(0.3, rel=0.1)
    assert dsc.noise_rms(np.zeros(100), floor=0.05) == 0.05
