"""Transmission estimation and validation against the logs: recovery of the rig's truth,
identifiability, the batched objective, uncertainties, and the validation stages."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from rigenergy.components import battery as bat
from rigenergy.errors import ConfigError
from rigenergy.study.estimation.transmission import (PARAMETERS, EstimationSettings, GASettings, TransmissionData,
                                  TransmissionProblem, count_local_minima, estimate_transmission, fit_ga,
                                  fit_slsqp, separate_minima, transmission_data, uncertainty)
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.logfile import read_log
from rigenergy.study.ingest.manifest import read_manifest
from rigenergy.study.ingest.settings import IngestSettings
from rigenergy.parameters.vehicle import load_vehicle, with_values
from rigenergy.study.validation.compare import validate_battery, validate_torque_converter

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tv():
    return load_vehicle(ROOT / "config/vehicles/test_vehicle.yaml")


@pytest.fixture(scope="module")
def cleaned():
    entries = {e.id: e for e in read_manifest(ROOT / "data/raw", ROOT / "config/vehicles")}
    return {lid: clean_log(read_log(e.file), e.vehicle, IngestSettings())[0] for lid, e in entries.items()}


@pytest.fixture(scope="module")
def truth():
    return yaml.safe_load((ROOT / "data/rig_truth/shipped.yaml").read_text())["true_values"]


def test_recovers_the_rigs_true_transmission(tv, cleaned, truth):
    data = [transmission_data(cleaned["tv-track-01"], tv, "tv-track-01", closing_samples=EstimationSettings().closing_samples)]
    rep = estimate_transmission(data, tv, EstimationSettings(), methods=("slsqp",))
    est = rep["estimate"]
    # J within 1 % (the Euler kernel's measured start gave +1.3 %, 3.5 of its standard errors);
    # nu is the weakly determined one: -10 % here, 1.4 standard errors (coverage spread +-10 %)
    assert est["inertia_kgm2"] == pytest.approx(truth["driveline.transmission.inertia_kgm2"], rel=0.01)
    assert est["coulomb_friction_Nm"] == pytest.approx(truth["driveline.transmission.coulomb_friction_Nm"], rel=0.05)
    assert est["viscous_friction_Nms_per_rad"] == pytest.approx(truth["driveline.transmission.viscous_friction_Nms"],
                                                                rel=0.15)
    # both SLSQP starts (low and high ends of the bounds) end in the same optimum: no local trap
    a, b = rep["runs"]
    assert np.allclose(a["params"], b["params"], rtol=1e-3)
    # the estimate explains the open-clutch speeds far better than the vehicle file's values
    assert rep["rms_rpm"] < 0.3 * rep["rms_rpm_nominal"]
    # and the estimated values lie within a few standard errors of the truth
    for k, tk in zip(PARAMETERS, ("driveline.transmission.inertia_kgm2", "driveline.transmission.coulomb_friction_Nm",
                                  "driveline.transmission.viscous_friction_Nms")):
        assert abs(est[k] - truth[tk]) < 10 * rep["std"][k]
    assert rep["maps"][0]["other_basins"] == 0


def _synthetic(tv, theta):
    """Open-clutch data made by the estimator's own model: torque steps at a few turbine speeds."""
    n = 600
    t = np.arange(n) * 0.1
    torque = np.where((t % 20) < 10, 250.0, 80.0)
    turb = np.clip(t % 30, 0, 20) * 6.0  # rad/s, ramps
    starts = np.array([0, 200, 400])
    lengths = np.array([200, 200, 200])
    d0 = TransmissionData("synthetic", t, torque, turb, np.zeros(n), starts, lengths, 0.1)
    prob = TransmissionProblem([d0], tv, 20)
    w = prob.simulate(np.array([theta]))[0][0]
    # measured speed = model speed; each interval starts from the same state (0) as generated
    w[starts] = 0.0
    d = TransmissionData("synthetic", t, torque, turb, w, starts, lengths, 0.1)
    return d


def test_slsqp_recovers_synthetic_parameters_exactly(tv):
    theta = np.array([1.1, 9.0, 0.06])
    d = _synthetic(tv, theta)
    st = EstimationSettings()
    prob = TransmissionProblem([d], tv, 20)
    assert prob.evaluate(theta[None, :])[0] < 1e-12
    r = fit_slsqp(prob, st.bounds, (0.3, 3.0, 0.01), st.slsqp)
    assert np.allclose(r["params"], theta, rtol=2e-3)
    hist = [h["objective"] for h in r["history"]]
    assert hist[-1] < 1e-3 * hist[0]


def test_population_is_one_batch_and_equals_single_runs(tv, cleaned):
    d = transmission_data(cleaned["tv-track-01"], tv, "x")
    prob = TransmissionProblem([d], tv, 20)
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(0.5, 2, 6), rng.uniform(2, 20, 6), rng.uniform(0.0, 0.1, 6)])
    batch = prob.evaluate(P)
    singles = np.array([prob.evaluate(p[None, :])[0] for p in P])
    assert np.allclose(batch, singles, rtol=1e-12, atol=0)
    assert prob.evaluations == 12


def test_ga_is_deterministic_with_its_seed_and_improves(tv, cleaned):
    d = transmission_data(cleaned["tv-track-02"], tv, "x")
    prob = TransmissionProblem([d], tv, 20)
    st = EstimationSettings()
    ga = GASettings(pop_size=12, n_gen=5, seed=11)
    a = fit_ga(prob, st.bounds, ga)
    b = fit_ga(prob, st.bounds, ga)
    assert a["params"] == b["params"] and a["objective"] == b["objective"]
    assert a["history"][-1]["objective"] <= a["history"][0]["objective"]
    assert a["evaluations"] <= 12 * 5


def test_uncertainty_is_sane(tv, cleaned):
    d = transmission_data(cleaned["tv-track-01"], tv, "x")
    prob = TransmissionProblem([d], tv, 20)
    u = uncertainty(prob, [1.36, 11.4, 0.037])
    c = np.array(u["correlation"])
    assert np.allclose(c, c.T) and np.allclose(np.diag(c), 1.0)
    assert np.all(np.abs(c) <= 1 + 1e-9)
    assert all(s > 0 for s in u["std"])
    assert 0 < u["n_effective"] <= u["n_samples"]
    # residuals of a grey-box fit are autocorrelated: the effective sample size is smaller
    assert u["lag1_autocorrelation"] > 0


def test_objective_summed_in_the_kernel_equals_the_residuals_mean_square(tv, cleaned):
    """The GA's path (squared errors summed in the kernel) against the residual path (simulated
    series, masked in numpy): the same objective, on two logs at once."""
    data = [transmission_data(cleaned[k], tv, k) for k in ("tv-track-01", "tv-track-02")]
    prob = TransmissionProblem(data, tv, 20)
    P = np.array([[1.36, 11.3, 0.037], [0.5, 2.0, 0.2], [3.0, 30.0, 0.0], [1.0, 8.0, 0.05], [2.0, 5.0, 0.1]])
    r = prob.residuals(P)
    assert r.shape == (5, sum(d.n_samples for d in data))
    assert np.allclose(prob.evaluate(P), np.mean(r * r, axis=1), rtol=1e-12, atol=0)


def test_model_error_intervals_on_a_linear_model():
    """Linear least squares, where the jackknife refits are exact: the linearised jackknife equals
    refitting without each group (numpy lstsq), and the cluster sandwich equals its textbook form;
    Student's t quantiles against scipy."""
    from scipy import stats

    from rigenergy.study.estimation.uncertainty import cluster_sandwich, linear_jackknife, t95

    rng = np.random.default_rng(5)
    n, k = 240, 12
    x = np.column_stack([np.ones(n), rng.normal(size=n), rng.uniform(size=n)])
    labels = np.repeat(np.arange(k), n // k)
    y = x @ [1.0, 2.0, -0.5] + rng.normal(size=n) + 3.0 * rng.normal(size=k)[labels]  # a shared error per block
    beta = np.linalg.lstsq(x, y, rcond=None)[0]
    r = x @ beta - y  # residual = model - data, jacobian = x
    std, shifts = linear_jackknife(x, r, labels, 4)
    refits = []
    for grp in np.array_split(np.arange(k), 4):
        keep = ~np.isin(labels, grp)
        refits.append(np.linalg.lstsq(x[keep], y[keep], rcond=None)[0])
    refits = np.array(refits)
    assert np.allclose(beta + shifts, refits, rtol=1e-9, atol=1e-12)
    assert np.allclose(std, np.sqrt(3 / 4 * np.sum((refits - refits.mean(0)) ** 2, axis=0)), rtol=1e-9)
    a_inv = np.linalg.inv(x.T @ x)
    meat = sum(np.outer(x[labels == i].T @ r[labels == i], x[labels == i].T @ r[labels == i]) for i in range(k))
    assert np.allclose(cluster_sandwich(x, r, labels), np.sqrt(np.diag(a_inv @ meat @ a_inv) * k / (k - 1)))
    # the shared block errors make the cluster errors wider than the iid ones
    iid = np.sqrt(np.diag(a_inv) * np.dot(r, r) / (n - 3))
    assert cluster_sandwich(x, r, labels)[0] > 1.5 * iid[0]
    for dof in (1, 3, 7, 11, 25):
        assert t95(dof) == pytest.approx(stats.t.ppf(0.975, dof), abs=2e-3)
    assert t95(100) == 1.96 and t95(0) == float("inf")


def test_estimate_reports_every_interval_and_skips_maps_on_request(tv, cleaned):
    from rigenergy.study.estimation.uncertainty import MODEL_ERROR_METHODS

    data = [transmission_data(cleaned["tv-track-01"], tv, "tv-track-01")]
    rep = estimate_transmission(data, tv, EstimationSettings(methods=("slsqp",), model_error="cluster"), maps=False)
    assert rep["maps"] == []
    u = rep["uncertainty"]
    assert set(u["half_width_95"]) == set(MODEL_ERROR_METHODS) and u["intervals"] == len(data[0].starts)
    hw = u["half_width_95"]
    for i, k in enumerate(PARAMETERS):
        assert rep["std"][k] == pytest.approx(hw["cluster"][i] / 1.96)
        assert hw["lack_of_fit"][i] == pytest.approx(hw["hessian"][i] * u["lack_of_fit_factor"])
        assert hw["max_lof_cluster"][i] == max(hw["lack_of_fit"][i], hw["cluster"][i])
    assert "_jacobian" not in u and "_residuals" not in u
    with pytest.raises(ConfigError) as exc:
        EstimationSettings.from_mapping({"model_error": "bootstrap"})
    assert exc.value.key == "model_error"


def test_coverage_settings_and_cases_are_seeded():
    from rigenergy.study.estimation.evaluation import cases
    from rigenergy.study.estimation.settings import CoverageSettings

    est = yaml.safe_load((ROOT / "config/config.yaml").read_text(encoding="utf-8"))["estimation"]
    cs = CoverageSettings.from_mapping(est["coverage"])
    assert cs.seeds == est["coverage"]["seeds"] and cs.rigs == tuple(est["coverage"]["rigs"])
    a, b = cases(cs), cases(cs)
    assert len(a) == cs.seeds * len(cs.rigs)
    assert all(x[0] == y[0] and np.array_equal(x[1], y[1]) and x[2] == y[2] for x, y in zip(a, b))
    for _, truth, _ in a:
        assert all(lo <= v <= hi for v, (lo, hi) in zip(truth, cs.ranges))
    assert len({round(float(t[0]), 9) for _, t, _ in a}) == len(a)  # drawn, not repeated
    for bad, key in (({"seed_count": 3}, "seed_count"), ({"rigs": ["pybamm"]}, "rigs"),
                     ({"ranges": {"inertia_kgm2": [2.0, 1.0]}}, "ranges.inertia_kgm2")):
        with pytest.raises(ConfigError) as exc:
            CoverageSettings.from_mapping(bad)
        assert exc.value.key == key


def test_local_minimum_counting():
    x = np.linspace(-2, 2, 41)
    X, Y = np.meshgrid(x, x, indexing="ij")
    two = np.minimum((X - 1) ** 2 + Y**2, (X + 1) ** 2 + Y**2 + 0.5) + 0.1
    one = (X - 0.3) ** 2 + 3 * Y**2 + 1.0
    assert count_local_minima(one) == 1 and separate_minima(one) == 0
    assert count_local_minima(two) == 2 and separate_minima(two) == 1


def test_battery_validation_is_exact_on_model_data(tv):
    b = tv.battery
    n = 3000
    t = np.arange(n) * 0.1
    cur = 80 + 60 * np.sin(t / 20)
    temp = np.full(n, 20.0)
    soc = bat.soc_at_starts_pct(70.0, cur, np.full(n, 0.1), b.capacity_Ah)
    u = bat.ocv_V(b, soc) - bat.resistance_ohm(b, soc, temp) * cur
    table = pd.DataFrame({"time_s": t, "battery_current_A": cur, "battery_temp_C": temp, "battery_soc_pct": soc,
                          "battery_voltage_V": u})
    _, s = validate_battery(table, tv, "model")
    assert s["voltage_rms_V"] < 1e-9 and s["soc_rms_pct"] < 1e-9
    # a pack with 40 % more resistance: the measured voltage is lower, the more so the higher the current
    aged = with_values(tv, {"battery.resistance_scale": 1.4})
    table["battery_voltage_V"] = bat.ocv_V(b, soc) - bat.resistance_ohm(aged.battery, soc, temp) * cur
    _, s2 = validate_battery(table, tv, "aged")
    assert s2["voltage_mean_V"] < 0
    assert s2["voltage_residual_vs"]["correlation_with_current"] < -0.99


def test_battery_validation_shows_the_aged_pack(tv, cleaned):
    _, s = validate_battery(cleaned["tv-battery-01"], tv, "tv-battery-01")
    # like the thesis (4.1.2): the measured voltage is lower than the nominal model's, most at
    # low SOC, and the SOC drifts apart over the drive
    assert s["voltage_mean_V"] < -1.0
    assert s["voltage_residual_vs"]["soc_below_30_pct_mean_V"] < s["voltage_residual_vs"]["soc_above_30_pct_mean_V"]
    assert abs(s["soc_end_residual_pct"]) > 1.0


def test_torque_converter_validation_follows_the_speeds(tv, cleaned, truth):
    est = {"inertia_kgm2": truth["driveline.transmission.inertia_kgm2"],
           "coulomb_friction_Nm": truth["driveline.transmission.coulomb_friction_Nm"],
           "viscous_friction_Nms_per_rad": truth["driveline.transmission.viscous_friction_Nms"]}
    series, s = validate_torque_converter(cleaned["tv-track-01"], tv, est, "tv-track-01")
    assert len(s["intervals"]) >= 10
    assert s["pump_rms_rpm"] < 40 and s["turbine_rms_rpm"] < 40
    # the model is not trivially the measurement: a converter with half the capacity is far worse
    weak = with_values(tv, {"driveline.torque_converter.capacity_factor": tv.driveline.torque_converter.capacity_factor * 0.5})
    _, s_weak = validate_torque_converter(cleaned["tv-track-01"], weak, est, "tv-track-01")
    assert s_weak["pump_rms_rpm"] > 3 * s["pump_rms_rpm"]


def test_cli_estimate_transmission(tmp_path):
    from rigenergy.cli import main

    rc = main(["estimate-transmission", "--raw", str(ROOT / "data/raw"), "--log", "tv-track-01", "--method", "slsqp",
               "--out", str(tmp_path), "--config", str(ROOT / "config/config.yaml"),
               "--vehicles", str(ROOT / "config/vehicles")])
    assert rc == 0
    out = json.loads((tmp_path / "estimate.json").read_text())
    for k in ("inertia_kgm2", "coulomb_friction_Nm", "viscous_friction_Nms_per_rad", "inertia_kgm2_std",
              "coulomb_friction_Nm_std", "viscous_friction_Nms_per_rad_std", "objective", "wall_time_s"):
        assert k in out
    assert out["inertia_kgm2"] == pytest.approx(1.35, rel=0.03)
    assert main(["estimate-transmission", "--raw", str(ROOT / "data/raw"), "--log", "nope", "--out", str(tmp_path),
                 "--config", str(ROOT / "config/config.yaml"), "--vehicles", str(ROOT / "config/vehicles")]) == 2


def test_settings_from_the_config_mapping():
    est = yaml.safe_load((ROOT / "config/config.yaml").read_text(encoding="utf-8"))["estimation"]
    st = EstimationSettings.from_mapping(est)  # fit_logs, validate_logs and vehicle_log are ignored
    assert st.bounds == tuple(tuple(est["bounds"][k]) for k in PARAMETERS)
    assert st.ga == GASettings(**est["ga"]) and st.hybrid_ga == GASettings(**est["hybrid_ga"])
    assert st.slsqp.starts == tuple(tuple(s[k] for k in PARAMETERS) for s in est["slsqp"]["starts"])
    assert (st.slsqp.maxiter, st.slsqp.ftol, st.slsqp.step) == (est["slsqp"]["maxiter"], est["slsqp"]["ftol"],
                                                                est["slsqp"]["step"])
    assert st.methods == tuple(est["methods"])
    assert (st.substeps, st.min_interval_samples, st.map_points) == (est["substeps"], est["min_interval_samples"],
                                                                     est["map_points"])
    assert (st.integrator, st.matched_start, st.closing_samples) == (est["integrator"], est["matched_start"],
                                                                     est["closing_samples"])
    assert EstimationSettings.from_mapping(None) == EstimationSettings()
    partial = EstimationSettings.from_mapping({"bounds": {"inertia_kgm2": [0.1, 2.0]}, "methods": ["slsqp"]})
    assert partial.bounds == ((0.1, 2.0),) + EstimationSettings().bounds[1:] and partial.methods == ("slsqp",)


@pytest.mark.parametrize("mapping, key", [
    ({"substep": 20}, "substep"),
    ({"bounds": {"inertia": [0.1, 1.0]}}, "bounds.inertia"),
    ({"ga": {"population": 10}}, "ga.population"),
    ({"hybrid_ga": {"generations": 3}}, "hybrid_ga.generations"),
    ({"slsqp": {"max_iter": 3}}, "slsqp.max_iter"),
    ({"slsqp": {"starts": [{"inertia_kgm2": 1.0, "coulomb_friction_Nm": 1.0, "viscous": 0.1}]}}, "slsqp.starts.viscous"),
    ({"methods": ["ga", "nlpql"]}, "methods"),
    ({"integrator": "rk4"}, "integrator"),
    ({"closing_samples": -1}, "closing_samples"),
])
def test_settings_reject_an_unknown_key_naming_it(mapping, key):
    with pytest.raises(ConfigError) as exc:
        EstimationSettings.from_mapping(mapping, where="cfg estimation")
    assert exc.value.key == key and str(exc.value).startswith(f"cfg estimation: key '{key}':")


# ----------------------------------------------------------------------------- issue 13: the nu bias

def _ode_means(tv, theta, torque, turb, w0, dt=0.1):
    """Reference 100 ms means of the open-clutch pump speed by scipy's adaptive integrator (rtol
    1e-10) on the data-sheet pump torque (not the kernel's resampled table or its steps)."""
    from scipy.integrate import solve_ivp

    from rigenergy.components import torque_converter as tcm

    tc = tv.driveline.torque_converter
    rho = tcm.rho_d5(tc.fluid_density_kgm3, tc.pump_diameter_m)
    j = theta[0] + tv.motor.rotor_inertia_kgm2
    out, w = [], w0
    for tq, wt in zip(torque, turb):
        def f(_, y):
            t_p = tcm.pump_torque_Nm(np.array([y[0]]), np.array([wt]), tc.speed_ratio, tc.capacity_factor, rho)[0]
            return [(tq - theta[1] - theta[2] * y[0] - t_p) / j, y[0]]
        sol = solve_ivp(f, (0.0, dt), [w, 0.0], rtol=1e-10, atol=1e-10)
        w, out = sol.y[0, -1], out + [sol.y[1, -1] / dt]
    return np.array(out)


def test_heun_sample_means_are_closer_to_the_ode_than_euler(tv):
    """A launch-like interval (torque steps, turbine ramp): Heun's 10 steps with trapezoid means
    against an adaptive reference, and against the Euler kernel's 20 steps with left sums."""
    n = 40
    t = np.arange(n) * 0.1
    torque = np.where(t < 2.0, 300.0, 120.0)
    turb = np.clip(t - 0.5, 0.0, None) * 40.0
    theta = np.array([1.2, 10.0, 0.05])
    ref = _ode_means(tv, theta, torque, turb, 30.0)
    d = TransmissionData("ode", t, torque, turb, np.full(n, 30.0), np.array([0]), np.array([n]), 0.1)
    heun = TransmissionProblem([d], tv, 10, "heun").simulate(theta[None, :])[0][0]
    euler = TransmissionProblem([d], tv, 20, "euler").simulate(theta[None, :])[0][0]
    e_heun, e_euler = np.max(np.abs(heun - ref)), np.max(np.abs(euler - ref))
    assert e_heun < 0.25 * e_euler and e_heun < 0.05  # rad/s; the speed noise is about 0.2
    with pytest.raises(Exception, match="integrator"):
        TransmissionProblem([d], tv, 10, "rk4")


def test_matched_start_reproduces_the_first_samples_mean(tv, cleaned):
    """With the matched start the simulated mean of every interval's first sample is its measured
    mean (the measured start put at the sample's beginning is half a sample late on a launch)."""
    d = transmission_data(cleaned["tv-track-01"], tv, "x", closing_samples=2)
    theta = np.array([[1.35, 11.5, 0.035]])
    m = d.motor_radps[d.starts]
    matched = TransmissionProblem([d], tv, 10, "heun", matched_start=True).simulate(theta)[0][0][d.starts]
    plain = TransmissionProblem([d], tv, 10, "heun").simulate(theta)[0][0][d.starts]
    # from a standstill the speed the mean asks for can be below 0 (the pump spins up inside the
    # sample): the start is floored at 0 there, so only intervals already turning must match
    moving = m > 10.0
    assert np.allclose(matched[moving], m[moving], rtol=0, atol=1e-3)
    assert np.max(np.abs(plain - m)) > 1.0  # the launches: the plain start misses by rad/s


def test_closing_samples_leave_the_end_of_every_open_interval_out(tv):
    n = 60
    lock = np.ones(n)
    lock[5:25] = 0.0   # 20 open samples
    lock[30:36] = 0.0  # 6 open: 4 after the 2 closing ones are left out, below min_samples 5
    table = pd.DataFrame({"time_s": np.arange(n) * 0.1, "motor_torque_Nm": np.full(n, 100.0),
                          "motor_speed_rpm": np.full(n, 900.0), "lockup_clutch": lock,
                          "wheel_speed_rpm": np.full(n, 20.0)})
    a = transmission_data(table, tv, "t", min_samples=5)
    b = transmission_data(table, tv, "t", min_samples=5, closing_samples=2)
    assert a.starts.tolist() == [5, 30] and a.lengths.tolist() == [20, 6]
    assert b.starts.tolist() == [5] and b.lengths.tolist() == [18]
    assert b.mask.sum() == 17 and not b.mask[23:].any()


def test_coverage_summary_counts_the_recovery_goals():
    from rigenergy.study.estimation.evaluation import summarise

    truths = [1.0, 2.0, 4.0, 1.0]
    ests = [1.05, 2.4, 5.5, 0.7]  # errors +5 %, +20 %, +37.5 %, -30 %
    rows = [{"truth": dict.fromkeys(PARAMETERS, t), "estimate": dict.fromkeys(PARAMETERS, e),
             "half_width_95": {"m": [0.1, 0.1, 0.1]}, "covered": {"m": [True, False, True]}} for t, e in zip(truths, ests)]
    s = summarise(rows, "m")
    for k in PARAMETERS:
        assert (s[k]["within_10_pct"], s[k]["within_25_pct"], s[k]["cases"]) == (1, 2, 4)
    assert s[PARAMETERS[0]]["covered"] == 4 and s[PARAMETERS[1]]["covered"] == 0
