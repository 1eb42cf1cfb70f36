"""Log kinds (docs/ingest.md): the manifest's optional ``source: vehicle | bench`` and the detection
of a log whose current the drive cannot explain."""

from pathlib import Path

import pandas as pd
import pytest

from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.study.discrepancy.signals import prepare_log
from rigenergy.study.ingest.clean import clean_log
from rigenergy.study.ingest.kind import detect_source, log_source
from rigenergy.study.ingest.logfile import IngestError, raw_from_frame
from rigenergy.study.ingest.manifest import read_manifest

ROOT = Path(__file__).resolve().parents[2]
VEHICLE = load_vehicle(ROOT / "config/vehicles/test_vehicle.yaml")
pytestmark = pytest.mark.unit


def _table(bench: bool):
    f = pd.read_csv(ROOT / "data/raw/tv-battery-01.csv", comment="#").iloc[:6000].reset_index(drop=True)
    if bench:  # the same current, but from a cycler: the machine stands still
        f[["motor_speed_rpm", "motor_torque_Nm", "vehicle_speed_kmh", "wheel_speed_rpm"]] = 0.0
        f["lockup_clutch"] = 0
    return clean_log(raw_from_frame(f, "k.csv"), VEHICLE)[0]


def test_detection_tells_bench_from_vehicle():
    assert detect_source(_table(False), VEHICLE)["kind"] == "vehicle"
    b = detect_source(_table(True), VEHICLE)
    assert b["kind"] == "bench" and b["idle_charge_share"] > 0.5
    assert log_source(_table(False), VEHICLE, "bench")["kind"] == "bench"  # the manifest wins


def test_bench_log_keeps_only_battery_signals():
    lg = prepare_log(_table(True), VEHICLE, "b")
    assert set(lg.masks) == {"voltage", "soc"} and lg.source["kind"] == "bench"


def test_manifest_source_key(tmp_path):
    (tmp_path / "a.csv").write_text("time_s\n0\n")
    text = ("format_version: 1\nlogs:\n- {id: a, file: a.csv, vehicle: test_vehicle, description: d, source: %s}\n")
    (tmp_path / "manifest.yaml").write_text(text % "bench")
    assert read_manifest(tmp_path, ROOT / "config/vehicles")[0].source == "bench"
    (tmp_path / "manifest.yaml").write_text(text % "cycler")
    with pytest.raises(IngestError, match="source: expected one of vehicle, bench"):
        read_manifest(tmp_path, ROOT / "config/vehicles")
