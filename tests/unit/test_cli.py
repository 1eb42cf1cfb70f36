"""The ``rigenergy`` command line: JSON summary, --out time series, one-line errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rigenergy.cli import main

from conftest import REPO

G = 9.80665
V5 = 5.0 / 3.6
D_RAMP = 5 * 480 * V5  # boomer_ramp: 5 x 480 s at 5 km/h (ramp triangles cancel)
VEHICLE = "config/vehicles/boomer.yaml"
CYCLE = "config/cycles/boomer_ramp.yaml"

TOP_KEYS = {"wheel_energy_positive_kWh", "energy_terms_kWh", "battery_energy_kWh", "regenerated_kWh", "losses_kWh",
            "soc_start_pct", "soc_end_pct", "mean_motor_efficiency", "duration_s", "distance_m"}
TERM_KEYS = {"inertia", "aerodynamic", "rolling", "grade", "wheel_inertia"}
LOSS_KEYS = {"battery", "inverter", "motor", "transmission_friction", "torque_converter", "gearbox", "differential",
             "dcdc", "brakes"}


def console_script() -> Path:
    exe = Path(sys.executable).parent / "rigenergy"
    assert exe.is_file(), f"console script not found next to {sys.executable}"
    return exe


def run_cli(*args, cwd=REPO):
    return subprocess.run([str(console_script()), *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def check_summary(summary: dict):
    assert TOP_KEYS <= set(summary)
    assert TERM_KEYS <= set(summary["energy_terms_kWh"])
    assert LOSS_KEYS <= set(summary["losses_kWh"])
    for k in TOP_KEYS - {"energy_terms_kWh", "losses_kWh"}:
        assert isinstance(summary[k], (int, float)), k
    for group in ("energy_terms_kWh", "losses_kWh"):
        for k, v in summary[group].items():
            assert isinstance(v, (int, float)), (group, k)
    # values worked by hand for the boomer on its ramp cycle
    assert summary["duration_s"] == pytest.approx(2700.0)
    assert summary["distance_m"] == pytest.approx(D_RAMP, rel=1e-4)
    assert summary["soc_start_pct"] == pytest.approx(95.0)
    assert summary["soc_end_pct"] < 95.0
    grade_kWh = 12600 * G * D_RAMP * math.sin(math.atan(0.14)) / 3.6e6
    assert summary["energy_terms_kWh"]["grade"] == pytest.approx(grade_kWh, rel=5e-3)
    assert 0.5 < summary["mean_motor_efficiency"] < 1.0
    assert summary["battery_energy_kWh"] > summary["wheel_energy_positive_kWh"] > grade_kWh
    assert all(v >= -1e-9 for v in summary["losses_kWh"].values())


def check_one_line_error(rc, stderr):
    assert rc != 0
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("rigenergy: error:")
    assert "Traceback" not in stderr


# ----------------------------------------------------------------------------- subprocess
def test_simulate_prints_json_and_writes_csv(tmp_path):
    out = tmp_path / "x.csv"
    proc = run_cli("simulate", "--vehicle", VEHICLE, "--cycle", CYCLE, "--out", out)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    check_summary(summary)
    # the time series: one row per 0.1 s interval of the 2700 s cycle
    df = pd.read_csv(out)
    assert len(df) == 27000
    for col in ("time_s", "dt_s", "speed_mps", "battery_current_A", "battery_voltage_V", "soc_pct",
                "motor_torque_Nm", "motor_speed_radps", "brake_power_W"):
        assert col in df.columns, col
    assert df["time_s"].iloc[0] == 0.0
    np.testing.assert_allclose(df["dt_s"], 0.1, rtol=1e-6)
    assert df["speed_mps"].max() == pytest.approx(V5, rel=1e-6)
    assert df["soc_pct"].iloc[0] == pytest.approx(95.0)
    e_bat = np.sum(df["battery_internal_power_W"] * df["dt_s"]) / 3.6e6
    assert e_bat == pytest.approx(summary["battery_energy_kWh"], rel=1e-6)
    assert np.sum(df["speed_mps"] * df["dt_s"]) == pytest.approx(summary["distance_m"], rel=1e-6)


def test_bad_vehicle_file_gives_one_line_and_no_traceback(tmp_path, boomer_text):
    bad = tmp_path / "bad.yaml"
    bad.write_text(boomer_text.replace("mass_kg: 12600 ", "mass_kgs: 12600\nmass_kg: 12600 "), encoding="utf-8")
    proc = run_cli("simulate", "--vehicle", bad, "--cycle", CYCLE)
    check_one_line_error(proc.returncode, proc.stderr)
    assert "mass_kgs" in proc.stderr and str(bad) in proc.stderr
    assert proc.stdout == ""


def test_non_utf8_vehicle_file_gives_one_line_and_no_traceback(tmp_path, boomer_text):
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(boomer_text.replace("about 20 degC", "about 20 \u00b0C").encode("latin-1"))
    proc = run_cli("simulate", "--vehicle", bad, "--cycle", CYCLE)
    check_one_line_error(proc.returncode, proc.stderr)


# ----------------------------------------------------------------------------- in process
def test_main_in_process_matches_the_console_script(capsys):
    rc = main(["simulate", "--vehicle", str(REPO / VEHICLE), "--cycle", str(REPO / CYCLE)])
    assert rc == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    check_summary(summary)
    assert captured.err == ""


def test_main_writes_parquet(tmp_path, capsys):
    out = tmp_path / "x.parquet"
    rc = main(["simulate", "--vehicle", str(REPO / VEHICLE), "--cycle", str(REPO / "config/cycles/track_shuttle.csv"),
               "--out", str(out)])
    assert rc == 0
    df = pd.read_parquet(out)
    assert len(df) == 3000  # 3001 samples of the shuttle
    summary = json.loads(capsys.readouterr().out)
    assert summary["duration_s"] == pytest.approx(float(df["dt_s"].sum()))


@pytest.mark.parametrize("case", ["missing_vehicle", "bad_cycle", "missing_cycle", "battery_limit"])
def test_main_errors_are_one_line(tmp_path, capsys, boomer_text, case):
    vehicle, cycle = REPO / VEHICLE, REPO / CYCLE
    if case == "missing_vehicle":
        vehicle = tmp_path / "none.yaml"
    elif case == "bad_cycle":
        cycle = tmp_path / "bad.csv"
        cycle.write_text("time_s,speed_kmh,grade_pct\n0,0,0\n1,fast,0\n", encoding="utf-8")
    elif case == "missing_cycle":
        cycle = tmp_path / "none.yaml"
    else:
        # the central boomer motor direct on the wheels: the demand is beyond OCV^2/(4R)
        vehicle = tmp_path / "hub.yaml"
        vehicle.write_text(boomer_text.replace("configuration: central ", "configuration: hub "), encoding="utf-8")
    rc = main(["simulate", "--vehicle", str(vehicle), "--cycle", str(cycle)])
    captured = capsys.readouterr()
    assert rc == 2
    check_one_line_error(rc, captured.err)
    assert captured.out == ""
    expected = {"missing_vehicle": "not found", "bad_cycle": "'fast'", "missing_cycle": "not found",
                "battery_limit": "battery cannot deliver"}[case]
    assert expected in captured.err


def test_out_is_not_written_on_error(tmp_path, capsys):
    out = tmp_path / "x.csv"
    rc = main(["simulate", "--vehicle", str(tmp_path / "none.yaml"), "--cycle", str(REPO / CYCLE), "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- rigenergy calibrate

def test_calibrate_reports_the_committed_record_fresh_or_stale(tmp_path, capsys, monkeypatch):
    """`rigenergy calibrate` compares fingerprints only (no computation): the repository's record is
    fresh (exit 0); with one seed more in the config it is stale (exit 1) and the refresh is named."""
    monkeypatch.chdir(REPO)
    assert main(["calibrate"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fresh"] and out["fingerprint"] == out["record_fingerprint"] and out["changed"] == []
    import yaml

    cfg = yaml.safe_load((REPO / "config/config.yaml").read_text())
    cfg["discrepancy"]["calibration"]["seeds"].append(4242)
    edited = tmp_path / "config.yaml"
    edited.write_text(yaml.safe_dump(cfg))
    assert main(["calibrate", "--config", str(edited)]) == 1
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert not out["fresh"] and out["changed"] == ["config block discrepancy"]
    assert "rigenergy calibrate --write" in captured.err
