"""The discrepancy workflow on rig logs with known hidden effects (a reduced evaluation matrix: one
seed per case, three pairs, three left-out effects; the full one is benchmarks/bench_discrepancy.py),
on the shipped logs (scored against data/rig_truth/shipped.yaml, read here only) and the model patch."""

from pathlib import Path

import numba
import numpy as np
import pytest
import yaml

from rigenergy.components import battery as bat
from rigenergy.errors import ConfigError
from rigenergy.parameters.patch import apply_patch, patch_overrides
from rigenergy.study.discrepancy import evaluation as ev
from rigenergy.study.discrepancy.analysis import rejection
from rigenergy.study.discrepancy.figures import FIGURES, write_figures
from rigenergy.study.discrepancy.settings import Settings, load_calibration, settings_from_config, validated_block
from rigenergy.study.discrepancy.signals import noise_rms
from rigenergy.study.discrepancy.stage import run_raw
from rigenergy.simulation.cycle import load_cycle
from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.simulation.qss import simulate_qss

ROOT = Path(__file__).resolve().parents[2]


def _reduced_cases():
    singles = [{"name": f"single_{e}", "kind": "single", "effects": {e: m}, "seed": 7, "left_out": []}
               for e, m in ev.MAGNITUDES.items()]
    free = [{"name": f"free_{s}", "kind": "effect_free", "effects": {}, "seed": s, "left_out": []} for s in (201, 202, 203, 204)]
    pairs = [{"name": f"pair_{a}+{b}", "kind": "pair", "effects": {a: ev.MAGNITUDES[a], b: ev.MAGNITUDES[b]},
              "seed": 8, "left_out": []} for a, b in ev.PAIRS[:3]]
    left = [{"name": f"leftout_{e}", "kind": "left_out", "effects": {e: ev.MAGNITUDES[e]}, "seed": 9, "left_out": [e]}
            for e in ("rc_polarisation", "torque_converter_slip", "auxiliary_load")]
    return singles + free + pairs + left


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    """The reduced matrix on the evaluation's full two-log design (the logs are part of the method:
    each candidate's evidence must appear in both), one seed per case, in two processes."""
    work = tmp_path_factory.mktemp("dsc_eval")
    return ev.score(ev.run_cases(_reduced_cases(), work, False, Settings(), ROOT / "config/vehicles",
                                  ROOT / "config/rig/scenarios.yaml", workers=2))


def test_reduced_matrix_meets_the_targets(evaluation):
    t = evaluation["targets"]
    print(yaml.safe_dump(t))
    # the targets
    assert t["single_named_right_pct"] >= 90
    assert t["magnitude_within_20pct_pct"] == 100
    assert t["gap_shrink_at_least_50_pct"] == 100
    assert t["effect_free_clean_pct"] >= 95
    assert t["pair_both_named_pct"] >= 80
    assert t["pair_magnitude_within_20pct_pct"] == 100  # the joint fit separates the two effects' sizes
    assert t["left_out_no_confident_wrong_pct"] >= 80


def test_left_out_auxiliary_load_is_not_blamed_on_its_confounded_twin(evaluation):
    """With auxiliary_load out of the library, current_sensor_offset fits the current but makes the
    voltage and SOC worse: the consistency rule rejects it and the verdict is an unexplained residual."""
    case, = [c for c in evaluation["cases"] if c["case"] == "leftout_auxiliary_load"]
    assert case["named"] == [] and case["verdict"] == "unexplained_residual"
    assert ("current_sensor_offset", "inconsistent") in [tuple(r) for r in case["rejected"]]


def _fit(**gains):
    return {"id": "x", "gain": sum(gains.values()), "gain_by_signal": gains}


def test_rejection_rule():
    s = Settings(margin=0.05, consistency=0.05)
    structured = {"current": [16.0, 15.0], "voltage": [0.1, 0.0], "soc": [0.0, 0.0]}
    # fits the current, ruins voltage and SOC: inconsistent
    r = rejection(_fit(current=15.0, voltage=-1.1, soc=-2.9), structured, s)
    assert r["reason"] == "inconsistent" and set(r["worse_signals"]) == {"voltage", "soc"}
    # judged with the accepted effects refitted around it (joint_change) where that is known: a loss
    # on the held-out gain that the refit removes is no contradiction
    f = dict(_fit(current=22.0, soc=6.6, voltage=-0.8), joint_change={"current": 22.0, "soc": 6.6, "voltage": 0.3})
    assert rejection(f, structured, s) is None
    f["joint_change"]["voltage"] = -0.06
    assert rejection(f, structured, s)["worse_signals"] == {"voltage": 0.06}
    # a gain on a signal that is already at its effect-free level is no evidence
    r = rejection(_fit(voltage=0.6), structured, s)
    assert r["reason"] == "at_noise_level"
    assert rejection(_fit(voltage=0.6), {"voltage": [0.1, 3.0]}, s) is None


def test_calibration_sets_margin_thresholds_and_floors(tmp_path):
    s = Settings(margin=0.05)
    cal = ev.calibrate(s, seeds=(1001, 1002), reduced=True, vehicles_dir=ROOT / "config/vehicles",
                       base_path=ROOT / "config/rig/scenarios.yaml", workers=2)
    assert [p["seed"] for p in cal["per_seed"]] == [1001, 1002]
    c = cal["settings"]
    assert c["margin"] >= max(s.margin, cal["margin_factor"] * cal["largest_gain"])
    for sig, st in cal["excess"].items():
        assert st["n"] == 4  # two logs per seed
        assert c["residual_threshold"][sig] >= cal["threshold_factor"] * st["max"] - 1e-12
        assert c["residual_threshold"][sig] >= s.residual_threshold[sig]
        assert c["excess_floor"][sig] == pytest.approx(max(st["max"], 0.0))
    path = tmp_path / "calibration.json"
    import json
    path.write_text(json.dumps(cal))
    s2 = s.calibrated(load_calibration(path))
    assert s2.margin == c["margin"] and s2.excess_floor == {**s.excess_floor, **c["excess_floor"]}
    path.write_text(json.dumps({"settings": {"margin": 0.1}}))
    with pytest.raises(ValueError, match="calibration.json.*residual_threshold"):
        load_calibration(path)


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
    f = run_raw(ROOT / "data/raw", out, ROOT / "config/vehicles", Settings(), transmission_path=est, figures=True)
    return f, truth, out


def test_shipped_logs_name_the_hidden_effects(shipped):
    f, truth, out = shipped
    named = {e["id"]: e["value"] for e in f["effects"]}
    assert set(named) == set(truth["effects"])
    for eid, e in truth["effects"].items():
        assert named[eid] == pytest.approx(e["magnitude"], rel=0.05)  # measured: within 1.3 %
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
    patched = apply_patch(vehicle, out / "model_patch.yaml")
    cyc = load_cycle(ROOT / "config/cycles/slope_route.yaml")
    e0 = simulate_qss(vehicle, cyc).energy_J("battery_power_W")
    e1 = simulate_qss(patched, cyc).energy_J("battery_power_W")
    assert e1 > e0 * 1.01  # the aux load and the resistance add energy
    assert patched.battery.capacity_Ah < vehicle.battery.capacity_Ah


def test_noise_estimate_from_differences():
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(0, 0.001, 5000)) + rng.normal(0, 0.3, 5000)
    assert noise_rms(x) == pytest.approx(0.3, rel=0.1)
    assert noise_rms(np.zeros(100), floor=0.05) == 0.05


def test_apply_patch_config_routes_the_patch_into_simulate(shipped, tmp_path, wf):
    """discrepancy.apply_patch: true makes rule simulate of the logged vehicle depend on the patch
    (and not the boomer's), and the adapter's library call changes the result with it."""
    from rigenergy.simulation.run import simulate_files

    f, truth, out = shipped
    repo = wf.copy_repository(tmp_path / "repo", extra=("data", "profiles"))
    cfg_path = repo / "config/config.yaml"
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["discrepancy"]["apply_patch"] = True
    cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    jobs = dict((rule, outs) for rule, outs in wf.dry_run_jobs(repo, "results/simulate/test_vehicle__slope_route__qss.json"))
    assert "discrepancy" in jobs
    jobs = [r for r, _ in wf.dry_run_jobs(repo, "results/simulate/boomer__slope_route__qss.json")]
    assert "discrepancy" not in jobs
    report_jobs = [r for r, _ in wf.dry_run_jobs(repo, "report")]
    assert "discrepancy_calibration" in report_jobs and "discrepancy_evaluation" not in report_jobs
    cfg["discrepancy"]["evaluation_in_report"] = True
    cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    assert "discrepancy_evaluation" in [r for r, _ in wf.dry_run_jobs(repo, "report")]
    s0, _ = simulate_files(ROOT / "config/vehicles/test_vehicle.yaml", ROOT / "config/cycles/slope_route.yaml")
    s1, _ = simulate_files(ROOT / "config/vehicles/test_vehicle.yaml", ROOT / "config/cycles/slope_route.yaml",
                           patch=out / "model_patch.yaml")
    assert s1["model_patch"] == str(out / "model_patch.yaml")
    assert s1["battery_energy_kWh"] > s0["battery_energy_kWh"] * 1.01  # the auxiliary load and resistance
    assert s1["soc_end_pct"] < s0["soc_end_pct"]  # ... and the faded capacity


# ----------------------------------------------------------------------------- settings, patch, figures, battery

def test_settings_from_mapping_rejects_unknown_keys_and_merges_signals():
    s = Settings.from_mapping({"margin": 0.1, "apply_patch": True, "calibration": {"seeds": [1]},
                               "evaluation_in_report": False, "residual_threshold": {"voltage": 3.0},
                               "candidates": ["capacity_fade"]})
    assert s.margin == 0.1 and s.candidates == ("capacity_fade",)
    assert s.residual_threshold == {**Settings().residual_threshold, "voltage": 3.0}
    assert Settings.from_mapping(None) == Settings()
    with pytest.raises(ConfigError, match="key 'margn': unknown key"):
        Settings.from_mapping({"margn": 0.1})
    with pytest.raises(ConfigError, match="noise_floor.volts"):
        Settings.from_mapping({"noise_floor": {"volts": 0.1}})
    with pytest.raises(ConfigError, match="unknown candidate 'capacity'"):
        Settings.from_mapping({"candidates": ["capacity"]})


def test_cli_settings_are_validated_like_the_workflow(tmp_path):
    """The command line reads the config's discrepancy block through the packaged schema (the one the
    workflow's config schema refers to): defaults filled, bad keys and values named."""
    cfg = {"discrepancy": {"margin": 0.2}}
    block = validated_block(cfg, "c.yaml")
    assert block is cfg["discrepancy"] and block["grid_points"] == 31 and block["calibration"]["margin_factor"] == 2.0
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump({"discrepancy": {"margin": 0.2, "n_blocks": 4}}))
    assert settings_from_config(path) == Settings(margin=0.2, n_blocks=4)
    path.write_text(yaml.safe_dump({"discrepancy": {"margn": 0.2}}))
    with pytest.raises(ConfigError, match="discrepancy.margn"):
        settings_from_config(path)
    path.write_text(yaml.safe_dump({"discrepancy": {"n_blocks": 1}}))
    with pytest.raises(ConfigError, match="discrepancy.n_blocks"):
        settings_from_config(path)
    workflow_schema = yaml.safe_load((ROOT / "src/rigenergy/io/schemas/config.schema.yaml").read_text())
    assert workflow_schema["properties"]["discrepancy"]["$ref"] == "discrepancy.schema.yaml"


def test_patch_overrides_and_apply_patch(tmp_path):
    vehicle = load_vehicle(ROOT / "config/vehicles/test_vehicle.yaml")
    over = patch_overrides(vehicle, {"capacity_fade": 0.1, "auxiliary_load": 500.0, "grade_error": 0.2})
    assert over == {"battery.cell.capacity_Ah": pytest.approx(vehicle.battery.cell.capacity_Ah * 0.9),
                    "aux_power_W": pytest.approx(vehicle.aux_power_W + 500.0)}  # a sensor effect is no override
    path = tmp_path / "patch.yaml"
    path.write_text(yaml.safe_dump({"effects": {"auxiliary_load": {"magnitude": 500.0},
                                                "current_sensor_offset": {"magnitude": 2.0}}}))
    patched = apply_patch(vehicle, path)
    assert patched.aux_power_W == pytest.approx(vehicle.aux_power_W + 500.0)
    assert patched.battery == vehicle.battery
    path.write_text(yaml.safe_dump({"effects": {}}))
    assert apply_patch(vehicle, path) is vehicle


def test_figures_plot_the_given_series(tmp_path):
    t = np.linspace(0.0, 100.0, 50)
    series = {"signals": ("voltage", "soc"), "units": {"voltage": "V", "soc": "%-points"},
              "logs": [{"log_id": "a", "end_s": 100.0,
                        "residuals": {"voltage": {"time_s": t, "before": np.sin(t), "after": 0.1 * np.sin(t)}}}]}
    findings = {"verdict": "explained", "effects": [{"id": "resistance_growth"}],
                "logs": {"a": {"signals": {"voltage": {"gap_before": 2.0, "noise_rms": 1.0}},
                               "effects": [{"gap_after": {"voltage": 0.5}}]}}}
    out = write_figures(series, findings, tmp_path)
    assert [p.name for p in out] == list(FIGURES) and all(p.stat().st_size > 0 for p in out)


def test_battery_resistance_factors_in_numpy_and_compiled():
    soc = np.array([0.0, 15.0, 30.0, 60.0])
    assert bat.low_soc_resistance_factor(soc, 2.0, 30.0) == pytest.approx([3.0, 1.5, 1.0, 1.0])
    temp = np.array([5.0, 25.0, 40.0])
    assert bat.temperature_resistance_factor(temp, 0.03, 25.0) == pytest.approx([1.6, 1.0, 1.0])

    from rigenergy.numerics.jit import register
    register()  # what the kernel modules do when imported

    @numba.njit
    def compiled(s, t):
        return bat.low_soc_resistance_factor(s, 2.0, 30.0) * bat.temperature_resistance_factor(t, 0.03, 25.0)

    assert compiled(15.0, 5.0) == bat.low_soc_resistance_factor(15.0, 2.0, 30.0) * bat.temperature_resistance_factor(5.0, 0.03, 25.0)
    assert compiled(50.0, 30.0) == 1.0


def test_ties_between_candidates_break_the_same_way_on_every_run():
    """Gains equal to 1e-9 noise variances (zero gains that differ in the last bits from run to
    run) are a tie; it goes to the first id alphabetically, so calibration.json is reproducible."""
    from rigenergy.study.discrepancy.analysis import gain_rank

    run_a = [{"id": "resistance_growth", "gain": 1.1e-16}, {"id": "capacity_fade", "gain": 0.0},
             {"id": "auxiliary_load", "gain": 0.5}]
    run_b = [{"id": "capacity_fade", "gain": 2.2e-16}, {"id": "resistance_growth", "gain": 0.0},
             {"id": "auxiliary_load", "gain": 0.5}]
    order_a = [f["id"] for f in sorted(run_a, key=gain_rank)]
    order_b = [f["id"] for f in sorted(run_b, key=gain_rank)]
    assert order_a == order_b == ["auxiliary_load", "capacity_fade", "resistance_growth"]
    assert min(run_a[:2], key=gain_rank)["id"] == min(run_b[:2], key=gain_rank)["id"] == "capacity_fade"


# --- battery / sensor side

def test_rc_voltage_with_a_time_constant_per_row():
    """One RC pair per row, each with its own time constant: the first-order recursion written out."""
    from types import SimpleNamespace

    from rigenergy.study.discrepancy.signals import _rc_voltage

    n, dt = 400, 0.1
    x = np.where(np.arange(n) % 150 < 60, 30.0, -5.0)[None, :]  # pulses of R0 i (V)
    taus = np.array([5.0, 35.0, 35.0, 600.0])
    v = _rc_voltage(SimpleNamespace(dt=np.full(n, dt)), x, taus, len(taus))
    for row, tau in zip(v, taus):
        d, ref, y = np.exp(-dt / tau), np.empty(n), 0.0
        for k in range(n):
            ref[k] = y
            y = d * y + (1.0 - d) * x[0, k]
        assert row == pytest.approx(ref, abs=1e-9)
    assert _rc_voltage(SimpleNamespace(dt=np.full(n, dt)), x, 35.0, 1)[0] == pytest.approx(v[1], abs=1e-12)


def test_twin_rule_names_the_rival_whose_own_signals_carry_evidence():
    """Made-up fits: a current-sensor offset and an auxiliary load fit the current alike; the offset
    is named only when its voltage (a signal the load does not move) gains more than the threshold."""
    from rigenergy.study.discrepancy.analysis import TWIN_EVIDENCE_MARGINS, _twin

    class NoSearch:
        def joint_change(self, cid, value, accepted, shape=None):
            return {"current": 18.0, "voltage": 0.04}

    s = Settings()
    aux = {"id": "auxiliary_load", "gain": 18.85, "value": 1760.0, "gain_by_signal": {"current": 18.85}}
    excess = {"current": [30.0], "voltage": [0.5], "soc": [0.0]}
    for voltage, named in ((0.046, "current_sensor_offset"), (-0.15, "auxiliary_load"),
                           (0.5 * TWIN_EVIDENCE_MARGINS * s.margin, "auxiliary_load")):
        off = {"id": "current_sensor_offset", "gain": 18.68 + voltage, "value": 2.95, "at_bound": False,
               "gain_by_signal": {"current": 18.68, "voltage": voltage, "soc": -0.003}}
        best = _twin(aux, [aux, off], {}, excess, NoSearch(), s)
        assert best["id"] == named
        assert (best.get("twin_of") == "auxiliary_load") == (named == "current_sensor_offset")


# --- drive side ---------------------------------------------

def test_bms_limits_derate_the_charge_current_in_the_cold(tmp_path):
    """battery.bms_limits of the test vehicle (factors written here from the file's table): 1C
    charge from 8 degC, 0.15C at 0 degC, none at -10 degC; the QSS's regeneration on a cold descent
    stays within the derated limit, the rest to the brakes; at 25 degC the same descent is not limited."""
    v = load_vehicle(ROOT / "config/vehicles/test_vehicle.yaml")
    fc, fd = bat.bms_current_factors(v.battery, 50.0, np.array([-10.0, 0.0, 8.0, 25.0]))
    np.testing.assert_allclose(fc, [0.0, 0.15, 1.0, 1.0])
    np.testing.assert_allclose(fd, [0.6, 1.0, 1.0, 1.0])
    assert bat.bms_current_factors(v.battery, 99.0, 25.0)[0] == pytest.approx(0.6)
    assert bat.bms_current_factors(v.battery, 97.5, 25.0)[0] == pytest.approx(1.0)  # full up to the regen cutoff
    ocv, r = bat.ocv_V(v.battery, 50.0), bat.resistance_ohm(v.battery, 50.0, 0.0)
    i_min, _ = bat.current_limits_A(v.battery, ocv, r, 50.0, 0.0)
    assert i_min == pytest.approx(-0.15 * 100 * 2)
    assert bat.current_limits_A(v.battery, ocv, r)[0] == pytest.approx(-200.0)  # without the state: the cell limit
    from rigenergy.simulation.cycle import cycle_from_segments
    cyc = cycle_from_segments({"name": "descent", "sample_rate_Hz": 10.0, "segments": [
        {"speed_kmh": 10.0, "duration_s": 120, "grade_pct": -14.0, "accel_mps2": 0.4}]}, "test")
    cold = simulate_qss(v, cyc, battery_temperature_C=-2.0, soc0_pct=50.0)
    warm = simulate_qss(v, cyc, battery_temperature_C=25.0, soc0_pct=50.0)
    lim = -0.12 * 200.0  # the factor at -2 degC
    assert np.min(cold.series["battery_current_A"]) >= lim - 1e-6
    assert np.min(warm.series["battery_current_A"]) < lim - 20.0
    assert np.sum(cold.series["brake_power_W"]) < np.sum(warm.series["brake_power_W"]) - 1e6  # (negative: absorbed)


def test_bms_limits_are_checked(tmp_path):
    text = (ROOT / "config/vehicles/test_vehicle.yaml").read_text(encoding="utf-8")
    bad = text.replace("charge_factor:        [0.0, 0.15, 0.5, 1.0]", "charge_factor:        [0.0, 0.15, 1.5, 1.0]")
    assert bad != text
    (tmp_path / "v.yaml").write_text(bad, encoding="utf-8")
    with pytest.raises(ConfigError, match="battery.bms_limits.charge_factor"):
        load_vehicle(tmp_path / "v.yaml")


def test_grade_bias_and_scale_differ_on_flat_and_steep_ground():
    """The torque signal's two grade-sensor candidates (synthetic 2-sample logs through the QSS): a
    scale moves the torque only where the grade is not zero, a bias by the same force on every grade."""
    from rigenergy.study.discrepancy.drive_signals import true_grade as _true_grade

    class _L:
        grade = np.array([0.0, 0.14, -0.14])
    np.testing.assert_allclose(_true_grade(_L, 0.1, 0.0), [0.0, 0.14 / 1.1, -0.14 / 1.1])
    np.testing.assert_allclose(_true_grade(_L, 0.0, 1.0), [-0.01, 0.13, -0.15])


def test_a_profiled_exponent_at_its_upper_end_is_not_named():
    """gearbox_idle_loss_power's exponent k is profiled up to 2.5: a fit there is a shape that does
    not fit (rejected at_bound, like a magnitude on its bound); inside the profile it is judged as usual."""
    s = Settings(margin=0.05, consistency=0.05)
    structured = {"torque": [5.0, 4.0]}
    fit = {"id": "gearbox_idle_loss_power", "value": 3.0, "gain": 1.0, "gain_by_signal": {"torque": 1.0},
           "shape": 2.5, "shape_at_bound": True}
    r = rejection(fit, structured, s)
    assert r["reason"] == "at_bound" and r["bound"] == 2.5
    assert rejection(dict(fit, shape=1.5, shape_at_bound=False), structured, s) is None


def test_report_says_no_gain_when_the_calibration_saw_none(shipped, tmp_path):
    """The report's calibration clause: a largest effect-free gain of 0 is "no gain", not "more than 0"."""
    import json

    from rigenergy.report.sections import discrepancy_section

    f = json.loads((shipped[2] / "findings.json").read_text())
    said = {}
    for gain in (0.0, 0.021):
        f["calibration"] = {"source": "calibration.json", "seeds": [1001, 1002, 1003], "largest_gain": gain,
                            "margin": 0.05}
        path = tmp_path / f"findings_{gain}.json"
        path.write_text(json.dumps(f))
        said[gain] = json.dumps(discrepancy_section(path), ensure_ascii=False, default=str)
    assert "no candidate gained anything" in said[0.0] and "more than 0" not in said[0.0]
    assert "no candidate gained more than 0.021" in said[0.021] and "twice that" in said[0.021]


def test_exponent_support_is_a_paired_test_over_the_blocks():
    """Synthetic block scores (2 logs x 5 folds, one profiled row and one nested row of 2 magnitudes):
    the profiled row better by 0.01 in every held-out block gives an infinite paired t; better in
    half the blocks and worse in the other half gives t = 0 (an exponent fitting the model error)."""
    from rigenergy.study.discrepancy.candidates import _exponent_support

    K, m = 5, 2
    def parts(diff):
        # rows: profile row 0 (magnitudes 0, 1), nested row 1 (magnitudes 0, 1); magnitude 1 is best
        out = {}
        for li, lid in enumerate(("a", "b")):
            p = np.ones((2 * m, K))
            p[1] = 0.5                      # the profiled row's best magnitude, every block
            p[3] = 0.5 + np.asarray(diff[li])  # the nested row's best magnitude
            out[(lid, "torque")] = p
        return out
    for diff, expect in (([[0.01] * K, [0.01] * K], np.inf), ([[0.01, -0.01] * 2 + [0.0], [-0.01, 0.01] * 2 + [0.0]], 0.0)):
        pp = parts(diff)
        sc = sum(pp.values())
        chosen = [(np.array([1]), np.ones(1))] * K  # the profiled row's magnitude 1 (a grid end: no interpolation)
        t = _exponent_support(sc, pp, chosen, [1], np.array([0.0, 1.0]))
        assert t == expect, (diff, t)
    # a consistent but noisy improvement: mean 0.01, sd 0.005 over 10 blocks -> t = 0.01 / (0.005 / sqrt(10))
    d = np.array([0.005, 0.015] * 5)
    pp = parts([d[:K], d[K:]])
    t = _exponent_support(sum(pp.values()), pp, [(np.array([1]), np.ones(1))] * K, [1], np.array([0.0, 1.0]))
    np.testing.assert_allclose(t, 0.01 / (np.std(d, ddof=1) / np.sqrt(10)))


def test_torque_signal_uses_logged_closed_clutch_below_the_engage_speed():
    """A synthetic log at 3 km/h with the clutch logged closed (below the model's 4 km/h engage
    speed): the steady intervals are in the torque mask, those logged open or below 1 km/h are not,
    and the torque QSS runs with its lockup closed there (qss_vehicle)."""
    from rigenergy.study.discrepancy.drive_signals import TORQUE_MIN_SPEED_MPS, qss_vehicle
    from rigenergy.study.discrepancy.signals import _torque_mask

    v = load_vehicle(ROOT / "config/vehicles/test_vehicle.yaml")
    assert v.driveline.torque_converter.engage_speed_kmh == 4.0  # the premise: 3 km/h is below it
    n = 300
    t = np.arange(n) * 0.1
    speed = np.full(n, 3.0 / 3.6)
    speed[200:] = 0.5 / 3.6                     # crawling below the signal's lowest speed
    lock = np.ones(n)
    lock[100:150] = 0.0                          # logged open
    mask = _torque_mask(t, np.zeros(n, int), lock, speed, np.full(n, 50.0), 11)
    assert mask[20:90].all() and not mask[100:149].any() and not mask[200:].any()
    q = qss_vehicle(v)
    assert q.driveline.torque_converter.engage_speed_kmh * 1 / 3.6 <= TORQUE_MIN_SPEED_MPS + 1e-12
    assert v.driveline.torque_converter.engage_speed_kmh == 4.0  # not mutated
    from rigenergy.simulation.cycle import Cycle
    cyc = Cycle("c", t[:100], speed[:100], np.zeros(100))
    locked = simulate_qss(q, cyc).series["lockup_engaged"]
    assert np.all(np.asarray(locked) == 1.0)
    assert np.all(np.asarray(simulate_qss(v, cyc).series["lockup_engaged"]) == 0.0)


def test_a_fold_is_scored_at_its_refined_value():
    """Held-out scores quadratic in the magnitude (synthetic: (x - 0.3)^2 on a grid of step 1): the
    fold's value is the parabola's minimum 0.3 and its held-out score read there is 0, not the
    nearest grid value's 0.09; at a grid end the grid value itself."""
    from rigenergy.study.discrepancy.candidates import _best_row, _fold_choice

    grid = np.arange(-3.0, 4.0)
    y = (grid - 0.3) ** 2
    x, rows, w = _fold_choice(grid, y, 0)
    np.testing.assert_allclose(x, 0.3)
    np.testing.assert_allclose(w @ y[rows], 0.0, atol=1e-12)
    x, rows, w = _fold_choice(grid, (grid - 5.0) ** 2, 0)
    assert x == 3.0 and list(rows) == [6] and list(w) == [1.0]
    # two rows: the second's grid minimum is higher (0.25 against 0.09) but its refined one lower
    two = np.concatenate([(grid - 0.3) ** 2 + 0.05, (grid - 0.5) ** 2])
    x, rows, w = _best_row(grid, two, 2)
    assert rows[0] >= len(grid) and abs(x - 0.5) < 1e-12
