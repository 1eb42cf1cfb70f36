"""Claims generated from the data (rigenergy.report.claims): one test per rule (bound, basin,
shrink, DDP narrative, ranking under the scaling law), on result dicts shaped as the stages write
them, and the basin test (rigenergy.study.estimation.basins) on objectives with known basins."""

from __future__ import annotations

import numpy as np
import pytest

from rigenergy.report import claims
from rigenergy.study.estimation.basins import basin_test, grid_minima


# ----------------------------------------------------------------------------- bound

def test_an_optimum_on_its_bound_says_so():
    # the hub_planetary case of the issue: 6.875 on the (2.29) bound 3.53-6.875
    gear = {"configurations": {
        "hub_planetary": {"stage": "planetary", "ratio_optimal": 6.875000000000001, "bounds_2_29": [3.5289, 6.875000000000001]},
        "central": {"stage": "gearbox", "ratio_optimal": 3.3675, "bounds_2_29": [1.7434, 3.85]}}}
    c = claims.gear_claims(gear)
    assert c["hub_planetary"]["at_bound"] == "upper"
    assert "at its upper bound (6.875)" in c["hub_planetary"]["sentence"]
    assert c["central"]["at_bound"] is None and "inside its bounds" in c["central"]["sentence"]
    assert claims.bound_claim("x", 1.001, (1.0, 2.0))["at_bound"] == "lower"
    assert claims.bound_claim("x", 1.02, (1.0, 2.0))["at_bound"] is None       # 2 % of the width: inside


# ----------------------------------------------------------------------------- basin

def _map(f, n=31, lo=-2.0, hi=2.0):
    x = np.linspace(lo, hi, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    return {"x": x.tolist(), "y": x.tolist(), "objective": f(X, Y).tolist()}


def test_local_minima_only_when_restarts_converge_elsewhere():
    # a flat valley along x = y with round-off ripples: many grid "minima", one basin
    def valley(X, Y):
        return (X - Y) ** 2 + 1e-9 * np.cos(40 * X) + 1.0
    mp = _map(valley)
    starts = grid_minima(mp)
    assert len(starts) > 1                                    # what a grid count would call minima
    ev = lambda P: valley(P[:, 0], P[:, 1])                   # noqa: E731
    b = basin_test(ev, [0.0, 0.0], [(-2, 2), (-2, 2)], (0, 1), starts)
    assert b["other_basins"] == 0
    c = claims.minima_claim(b, grid_minima=len(starts))
    assert c["local_minima"] == 0 and "One basin" in c["sentence"] and "local minima" not in c["sentence"]

    # two wells of different depth: a restart from the shallow one stays there
    def wells(X, Y):
        return np.minimum((X - 1) ** 2 + Y**2, (X + 1) ** 2 + Y**2 + 0.3)
    mp = _map(wells)
    ev = lambda P: wells(P[:, 0], P[:, 1])                    # noqa: E731
    b = basin_test(ev, [1.0, 0.0], [(-2, 2), (-2, 2)], (0, 1), grid_minima(mp))
    assert b["other_basins"] == 1 and b["basins"][0]["objective"] == pytest.approx(0.3, abs=1e-6)
    c = claims.minima_claim(b)
    assert c["local_minima"] == 1 and "1 other local minimum" in c["sentence"]
    assert claims.minima_claim(None)["tested"] is False


# ----------------------------------------------------------------------------- shrink

def test_explained_only_when_the_gap_shrank():
    # the motor torque: before = after 2.989, noise 2.762 -> not explained
    t = claims.shrink_claim("motor torque", 2.988511924, 2.988511924, 2.762318047, unit="N m")
    assert t["verdict"] == "not_explained" and not t["shrank"]
    assert "explained" not in t["sentence"].replace("not explained", "")
    v = claims.shrink_claim("voltage", 5.3208, 0.2505, 0.2431, unit="V")
    assert v["verdict"] == "explained" and "5.32 to 0.251" in v["sentence"]
    assert claims.shrink_claim("current", 2.65, 1.5, 0.65)["verdict"] == "reduced"
    assert claims.shrink_claim("speed", 0.52, 0.52, 0.5)["verdict"] == "at_noise_level"
    findings = {"logs": {"tv-battery-01": {"signals": {
        "torque": {"rms_before": 2.988511924, "rms_after": 2.988511924, "noise_rms": 2.762318047, "unit": "N*m"},
        "voltage": {"rms_before": 5.3208, "rms_after": 0.2505, "noise_rms": 0.2431, "unit": "V"}}}}}
    per = claims.discrepancy_signal_claims(findings)["tv-battery-01"]
    assert per["torque"]["verdict"] == "not_explained" and per["voltage"]["verdict"] == "explained"


# ----------------------------------------------------------------------------- DDP narrative

def _ddp(speeds, shares, binds=False, aux=True, boundaries=()):
    secs = [{"label": f"s{i}", "start_m": 200.0 * i, "end_m": 200.0 * (i + 1), "grade_pct": g, "mean_speed_kmh": v,
             "speed_limit_kmh": lim, "at_limit_share": sh}
            for i, (g, v, lim, sh) in enumerate(zip((14, 0, -14, 0), speeds, (8, 10, 8, 10), shares))]
    return {"sections": secs, "time_limit_binds": binds, "lambda_W": 486.0 if binds else 0.0, "trip_time_s": 507.0,
            "max_trip_time_s": 870.0, "auxiliaries": aux, "boundaries": list(boundaries),
            "constant_speed": {"speed_kmh": 10.0, "capped_at_limits": True, "saving_kWh": 0.0142, "saving_pct": 0.39},
            "route_reference_drive": {"cruise_speed_kmh": 5.0, "trip_time_s": 869.7, "saving_kWh": 0.503, "saving_pct": 12.1}}


def test_ddp_narrative_states_the_profile_against_limits_and_reference():
    dip = {"at_m": 600.0, "grade_before_pct": 0.0, "grade_after_pct": -14.0, "limit_kmh": 8.0, "reference_kmh": 8.0,
           "min_speed_kmh": 6.5, "dip_kmh": 1.5, "dip_length_m": 5.0, "motor_before": "coasting", "motor_after": "coasting"}
    n = claims.ddp_narrative(_ddp((7.95, 9.88, 7.99, 9.88), (0.99, 0.94, 0.995, 0.95), boundaries=[dip]))
    assert n["mode"] == "at_limits" and n["share_at_limit"] > 0.9
    assert "drives at the speed limits" in n["sentence"] and "faster downhill" not in n["sentence"]
    assert "does not bind" in n["sentence"] and "12.1 %" in n["sentence"]
    assert "dips to 6.5 km/h" in n["sentence"] and "coasts" in n["sentence"]
    assert "on both sides of it the vehicle coasts" in n["sentence"] and "after it, it" not in n["sentence"]
    dip2 = dict(dip, motor_after="driving")
    n2 = claims.ddp_narrative(_ddp((7.95, 9.88, 7.99, 9.88), (0.99, 0.94, 0.995, 0.95), boundaries=[dip2]))
    assert "before it the vehicle coasts" in n2["sentence"] and "after it, it drives" in n2["sentence"]
    # traction only, slower than the limits: the per-section speeds and the comparisons
    n = claims.ddp_narrative(_ddp((5.21, 4.67, 5.07, 4.65), (0, 0, 0, 0), binds=True, aux=False))
    assert n["mode"] == "below_limits"
    assert "Downhill it drives faster than on the flat (5.1 against 4.7 km/h)" in n["sentence"]
    assert "binds (lambda = 486 W)" in n["sentence"]


# ----------------------------------------------------------------------------- ranking under the scaling law

def test_ranking_claim_names_the_scaling_law_and_its_alternatives():
    row = lambda e, eta: {"energy_kWh": e, "motor_efficiency": {"motoring": eta}}  # noqa: E731
    summary = {"cycles": ["boomer_ramp"], "robustness": {
        "samples": 400, "win_share": {"axle": 0.57, "hub_planetary": 0.43}, "nominal_ranking_share": 0.43,
        "motor_scaling_variables": ["length", "diameter", "both"]},
        "motor_scaling": {"variable": "diameter", "cycles": {"boomer_ramp": {
            "variables": ["diameter", "length"],
            "ranking": {"diameter": ["hub_planetary", "axle"], "length": ["axle", "hub_planetary"]},
            "by_variable": {"diameter": {"hub_planetary": row(27.84, 0.84), "axle": row(27.96, 0.91)}}}}}}
    c = claims.ranking_claim(summary)
    assert c["ranking"] == ["hub_planetary", "axle"] and c["changes_under"] == ["length"]
    assert "hub + planetary 27.84 < axle 27.96 kWh" in c["sentence"]
    assert "active length" in c["sentence"] and "axle needs the least energy in 57 %" in c["sentence"]


def test_reconciliation_table_names_the_reference_and_the_differences():
    model = {"mass_kg": 12526.0, "pack_kWh": 52.3, "pack_cells": "200s4p 20 Ah"}
    rec = {"reference": "Configuration comparison (central)", "rows": [
        {"section": "Duty-cycle energy breakdown", "energy_kWh": 29.58, "gap_kWh": -0.157,
         "model": dict(model, mass_kg=12600.0), "why": ["mass 12600 kg (+74 kg)"]},
        {"section": "Sensitivity", "energy_kWh": 29.74, "gap_kWh": 0.0, "model": model, "why": []},
        {"section": "Configuration comparison (central)", "energy_kWh": 29.74, "gap_kWh": 0.0, "model": model, "why": []}],
        "logs": []}
    t = claims.reconciliation_table(rec)
    assert "Sensitivity use the same model" in t["sentence"]
    assert t["table"]["rows"][0][4] == "-157.0 Wh" and t["table"]["rows"][2][5] == "reference"
    assert t["logs_table"] is None
