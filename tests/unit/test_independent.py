"""Independent test data (issue 13): the variant rig (its own mechanics, battery, BMS and logger)
and PyBaMM bench logs, through ingest, estimation and the discrepancy stage."""

from pathlib import Path

import numpy as np
import pytest

from rigenergy.study.discrepancy.stage import run_raw
from rigenergy.study.estimation.transmission import EstimationSettings, estimate_transmission, transmission_data
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.kind import detect_source
from rigenergy.study.ingest.logfile import read_log
from rigenergy.study.ingest.manifest import read_manifest
from rigenergy.synthetic.variant import LOGS, VariantTruth, make_variant_logs

ROOT = Path(__file__).resolve().parents[2]
VEH = ROOT / "config/vehicles"
pytestmark = pytest.mark.unit
SHORT = {**LOGS, "va-deep": {**LOGS["va-deep"], "repeat": 1}, "va-bench": {**LOGS["va-bench"], "bench_s": 400.0}}


def test_variant_logs_pass_ingest_and_the_bench_log_is_detected(tmp_path):
    rec = make_variant_logs(VariantTruth(), 3, tmp_path, logs=("va-deep", "va-bench"), vehicles_dir=VEH, design=SHORT)
    kinds = {}
    for e in read_manifest(tmp_path, VEH):
        assert e.source is None  # the variant does not say: the pipeline detects it
        table, _ = clean_log(read_log(e.file), e.vehicle)
        kinds[e.id] = detect_source(table, e.vehicle)["kind"]
        assert np.nanmin(table["motor_speed_rpm"]) < 0 or e.id == "va-bench"  # noisy, slightly negative speeds
    assert kinds == {"va-deep": "vehicle", "va-bench": "bench"}
    assert abs(rec["logs"]["va-deep"]["bms_offset_pct"]) <= 2.0


@pytest.mark.slow
def test_variant_effect_free_and_capacity_fade(tmp_path):
    """Effect-free variant logs (a coulomb-counting BMS with a start offset, lockup by turbine speed):
    nothing named; with capacity fade on top: the fade, within 20 %."""
    make_variant_logs(VariantTruth(), 1, tmp_path / "free", logs=("va-deep", "va-cold", "va-bench"), vehicles_dir=VEH)
    f = run_raw(tmp_path / "free", tmp_path / "o1", vehicles_dir=VEH, figures=False)
    assert f["effects"] == [] and f["verdict"] == "no_missing_effect"
    assert f["logs"]["va-bench"]["source"]["kind"] == "bench"
    make_variant_logs(VariantTruth(effects={"capacity_fade": 0.12}), 1, tmp_path / "fade", vehicles_dir=VEH)
    f = run_raw(tmp_path / "fade", tmp_path / "o2", vehicles_dir=VEH, figures=False)
    assert [e["id"] for e in f["effects"]] == ["capacity_fade"]
    assert abs(f["effects"][0]["value"] - 0.12) < 0.2 * 0.12


@pytest.mark.slow
def test_estimation_on_variant_logs_recovers_and_covers(tmp_path):
    truth = {"inertia_kgm2": 1.1, "coulomb_friction_Nm": 6.0, "viscous_friction_Nms_per_rad": 0.07}
    make_variant_logs(VariantTruth(inertia_kgm2=1.1, coulomb_friction_Nm=6.0, viscous_friction_Nms=0.07), 12, tmp_path,
                      logs=("va-deep",), vehicles_dir=VEH)
    e = read_manifest(tmp_path, VEH)[0]
    st = EstimationSettings(methods=("slsqp",), map_points=3)
    d = transmission_data(clean_log(read_log(e.file), e.vehicle)[0], e.vehicle, e.id, closing_samples=st.closing_samples)
    r = estimate_transmission([d], e.vehicle, st)
    assert abs(r["estimate"]["inertia_kgm2"] / 1.1 - 1) < 0.10
    for k in ("coulomb_friction_Nm", "viscous_friction_Nms_per_rad"):
        assert abs(r["estimate"][k] / truth[k] - 1) < 0.25
    for k, v in truth.items():  # the 95 % interval covers the truth
        assert abs(r["estimate"][k] - v) <= 1.96 * r["std"][k], (k, r["estimate"][k], r["std"][k])


@pytest.mark.slow
def test_pybamm_bench_logs(tmp_path):
    pytest.importorskip("pybamm")
    from rigenergy.parameters.vehicle import load_vehicle
    from rigenergy.synthetic.pybamm_source import make_pybamm_logs

    v = load_vehicle(VEH / "test_vehicle.yaml")
    t = np.arange(0, 900, 0.1)
    cur = np.where((t % 120) < 40, 300.0, 5.0)
    make_pybamm_logs(tmp_path, {"pb-1": (t, cur)}, v, aged=False, seed=2, soc0=80.0)
    f = run_raw(tmp_path, tmp_path / "o", vehicles_dir=VEH, figures=False)
    assert f["logs"]["pb-1"]["source"]["kind"] == "bench"
    assert not [e for e in f["effects"] if not e["partial"] and f["verdict"] != "unexplained_residual"]


@pytest.mark.slow
def test_coverage_evaluation_writes_its_documented_keys(tmp_path):
    """One drawn case on the variant rig through rule estimation_coverage's function: the file has
    the keys of docs/outputs.md and its counts agree with its own cases."""
    import json

    from rigenergy.study.estimation.evaluation import coverage
    from rigenergy.study.estimation.uncertainty import MODEL_ERROR_METHODS

    out = coverage({"coverage": {"seeds": 1, "rigs": ["variant"], "seed": 7}}, tmp_path / "coverage.json",
                   ROOT / "config/rig/scenarios.yaml", VEH)
    assert json.loads((tmp_path / "coverage.json").read_text()) == json.loads(json.dumps(out))
    rig = out["rigs"]["variant"]
    assert set(rig["methods"]) == set(MODEL_ERROR_METHODS) and rig["cases"] == 1
    case = out["cases"][0]
    for i, (k, p) in enumerate(rig["parameters"].items()):
        assert set(p) == {"cases", "covered", "coverage_pct", "mean_error", "mean_abs_error", "max_abs_error",
                          "within_10_pct", "within_25_pct", "mean_half_width"}
        err = abs(case["estimate"][k] / case["truth"][k] - 1)
        assert (p["within_10_pct"], p["within_25_pct"]) == (int(err <= 0.10), int(err <= 0.25))
        lo, hi = out["ranges"][k]
        assert lo <= case["truth"][k] <= hi
        hw = case["half_width_95"][out["model_error"]][i]
        assert p["covered"] == int(abs(case["estimate"][k] - case["truth"][k]) <= hw)
        assert p["mean_error"] == pytest.approx(case["estimate"][k] / case["truth"][k] - 1)
    assert abs(case["estimate"]["inertia_kgm2"] / case["truth"]["inertia_kgm2"] - 1) < 0.10


# --- battery / sensor side

@pytest.mark.parametrize("truth, expected", [  # about 5 s each
    # an RC pair of 35 s (the model's default is 60 s): named with its fitted time constant
    (VariantTruth(effects={"rc_polarisation": 0.5}), {"rc_polarisation": 0.5}),
    # a 1.2 % voltage-sensor gain (logged = true (1 + m)): in the vocabulary
    (VariantTruth(voltage_gain=0.012), {"voltage_sensor_gain": 0.012}),
    # a 3 A current-sensor offset with a BMS that only counts: told apart from an auxiliary load
    (VariantTruth(effects={"current_sensor_offset": 3.0}), {"current_sensor_offset": 3.0}),
    # a Butler-Volmer overpotential (no candidate has its shape): unexplained, nothing confident
    (VariantTruth(bv_exchange_A=60.0), {}),
], ids=["rc_35s", "voltage_gain", "current_offset", "butler_volmer"])
def test_variant_battery_and_sensor_effects(tmp_path, truth, expected):
    make_variant_logs(truth, 1, tmp_path / "raw", vehicles_dir=VEH)
    f = run_raw(tmp_path / "raw", tmp_path / "out", vehicles_dir=VEH, figures=False)
    named = {e["id"]: e for e in f["effects"]}
    if not expected:
        assert f["verdict"] == "unexplained_residual" and all(e["partial"] for e in f["effects"])
        return
    assert list(named) == list(expected) and f["verdict"] == "explained"
    for eid, m in expected.items():
        assert abs(named[eid]["value"] - m) < 0.2 * abs(m)
    if "rc_polarisation" in named:  # the fitted time constant, not the model's 60 s
        assert 35.0 * 0.7 < named["rc_polarisation"]["tau_s"] < 35.0 * 1.3
# --- drive side ---------------------------------------------

def test_variant_lockup_slip_and_cold_charge_derating():
    """The variant's own physics (synthetic): an engaged lockup that slips 3 % turns the motor 3 %
    faster than the turbine while engaged; near freezing its BMS keeps the charge current within
    the vehicle file's derated limit (battery.bms_limits), which the same log without derating
    exceeds."""
    from rigenergy.components import battery as bat
    from rigenergy.components.driveline import topology
    from rigenergy.parameters.vehicle import load_vehicle
    from rigenergy.synthetic.variant import COLD, drive_signals

    v = load_vehicle(VEH / "test_vehicle.yaml")
    ratio = topology(v).ratio / float(v.wheel_radius_m)
    sig = drive_signals(v, VariantTruth(effects={"lockup_slip": 0.03}), COLD, 1, 80.0, 20.0, 20.0)
    locked = (sig["lock"] > 0.5) & (sig["v"] > 1.5)
    assert locked.sum() > 1000
    np.testing.assert_allclose(sig["w"][locked] / (ratio * sig["v"][locked]), 1.03, rtol=1e-9)
    lim = {}
    for derate in (True, False):
        s = drive_signals(v, VariantTruth(bms_derating=derate), COLD, 1, 80.0, -4.0, -8.0)
        fc, _ = bat.bms_current_factors(v.battery, s["soc"], s["temp"])
        lim[derate] = float(np.min(s["i"] + fc * v.battery.cell.max_charge_current_A * v.battery.cells_in_parallel))
    assert lim[True] > -1.0      # within the limit (the fixed point's tolerance: 1 A)
    assert lim[False] < -10.0    # the case exists: without the BMS the regeneration exceeds it


@pytest.mark.slow
def test_variant_drive_side_candidates(tmp_path):
    """Variant logs (synthetic) with a slipping engaged lockup and a grade-sensor bias: each named
    right, within 20 %; the effect-free logs with a cold drive at -4 degC (the BMS's charge
    derating binds) name nothing."""
    from rigenergy.study.discrepancy.evaluation import run_case
    from rigenergy.study.discrepancy.settings import Settings
    from rigenergy.study.discrepancy.sources import variant_cases

    cases = {c["name"]: c for c in variant_cases(seeds=(1,))}
    for name, eid, m in (("variant_single_lockup_slip_1", "lockup_slip", 0.03),
                         ("variant_single_grade_bias_1", "grade_bias", 1.0),
                         ("variant_free_cold_derating_1", None, None)):
        res = run_case(cases[name], tmp_path, False, Settings(), vehicles_dir=VEH)["result"]
        named = [e["id"] for e in res["effects"]]
        if eid is None:
            assert named == [] and res["verdict"] == "no_missing_effect", res["verdict"]
        else:
            assert named[:1] == [eid], named
            assert abs(res["effects"][0]["value"] - m) <= 0.2 * m
