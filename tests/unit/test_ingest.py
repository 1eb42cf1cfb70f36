"""The ingest stage (rigenergy.study.ingest, docs/ingest.md) on synthetic logs made in tmp_path.

1. Valid logs: outputs, the uniform grid, BOM/CRLF, metadata, extra columns, empty cells, short
   gaps interpolated and long gaps split into segments, duplicates, outliers, 100 Hz logs, counts
   that add up, byte-stable outputs.
2. Every error: its message names the file, the line, the column, what was expected, the hint.
3. Nothing is written on error; outputs appear complete or not at all.
4. The command line, MF4 files, the settings and the Snakemake rule.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

import ingest_helpers as h
from rigenergy.cli import main
from rigenergy.errors import ConfigError
from rigenergy.io.logformat import COLUMNS, ID_PATTERN, OPTIONAL, QUANTITY, REQUIRED
from rigenergy.study.ingest.clean import SIGNALS, clean_log, uniform_grid
from rigenergy.study.ingest.logfile import IngestError, raw_from_frame, read_log
from rigenergy.study.ingest.manifest import read_manifest
from rigenergy.study.ingest.settings import IngestSettings
from rigenergy.study.ingest.stage import ingest, ingest_stage
from rigenergy.parameters.vehicle import load_vehicle

REPO = Path(__file__).resolve().parents[2]
FIRST_DATA_LINE = len(h.METADATA) + 2  # metadata lines, then the header, then row 0


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(h.VEHICLES_DIR / "test_vehicle.yaml")


@pytest.fixture(scope="module")
def signals():
    return h.make_signals(duration_s=60.0, seed=7)


def cleaned(path, vehicle, **settings):
    return clean_log(read_log(path), vehicle, IngestSettings(**settings))


def log_error(path, vehicle=None) -> IngestError:
    """The IngestError of reading (and cleaning) one log; checks that it names the file in one line."""
    with pytest.raises(IngestError) as exc:
        raw = read_log(path)
        clean_log(raw, vehicle or load_vehicle(h.VEHICLES_DIR / "test_vehicle.yaml"))
    err = exc.value
    assert err.file == str(path)
    assert str(err).startswith(f"{path}: ")
    assert "\n" not in str(err)
    return err


def replace_cell(data: bytes, row: int, column: str, text: str) -> bytes:
    """The CSV bytes with the cell (row, column) replaced by ``text`` (rows count from 0)."""
    lines = data.split(b"\n")
    header = lines[len(h.METADATA)].decode().split(",")
    k = len(h.METADATA) + 1 + row
    fields = lines[k].decode().split(",")
    fields[header.index(column)] = text
    lines[k] = ",".join(fields).encode()
    return b"\n".join(lines)


def on_grid(t: np.ndarray, t0: float, hz: float) -> bool:
    k = (t - t0) * hz
    return bool(np.all(np.abs(k - np.round(k)) < 1e-6))


# ============================================================================ 1. valid logs

def test_ingest_writes_table_quality_and_figure(tmp_path):
    raw = h.make_raw_dir(tmp_path / "raw")
    summary = ingest(raw, tmp_path / "out", h.VEHICLES_DIR, figures_dir=tmp_path / "figures")
    assert [log["id"] for log in summary["logs"]] == ["drive-a", "drive_b"]
    for log_id in ("drive-a", "drive_b"):
        table = pd.read_parquet(tmp_path / "out" / f"{log_id}.parquet")
        q = json.loads((tmp_path / "out" / f"{log_id}.quality.json").read_text(encoding="utf-8"))
        png = (tmp_path / "figures" / f"{log_id}_quality.png").read_bytes()
        assert png.startswith(b"\x89PNG")
        signals = [c for c in SIGNALS]
        assert list(table.columns[:2]) == ["time_s", "segment"]
        assert set(signals) <= set(table.columns)
        assert {f"filled_{c}" for c in signals} <= set(table.columns)
        assert {f"outlier_{c}" for c in signals} <= set(table.columns)
        assert table["in_gap"].dtype == bool
        t = table["time_s"].to_numpy()
        assert t[0] == 0.0 and on_grid(t, 0.0, 10.0)
        assert np.allclose(np.diff(t), 0.1)
        assert (table["segment"] == 0).all()
        assert q["id"] == log_id and q["vehicle"] == "test_vehicle" and q["manifest_ambient_temp_C"] == 12.0
        assert q["file"] == f"{log_id}.csv"
        assert q["metadata_lines"] == h.METADATA
        assert q["rows"]["read"] == q["rows"]["kept"] + q["rows"]["exact_duplicates_removed"] + \
            q["rows"]["conflicting_duplicates_removed"]
        assert q["grid"]["points"] == len(table)
        assert q["gaps"]["found"] > 0  # the generator drops rows
        assert q["gaps"]["found"] == q["gaps"]["interpolated"] + q["gaps"]["segment_splits"]
        assert q["grid"]["points_inside_interpolated_gaps"] == int(table["in_gap"].sum())
        assert q["totals"]["outlier_samples"] == 0, "a clean synthetic log has no outliers"
        for c in ("vehicle_speed_kmh", "motor_speed_rpm"):
            assert q["unit_checks"][c]["status"] == "ok"
            assert abs(q["unit_checks"][c]["ratio"] - 1.0) < 0.01
        log = next(x for x in summary["logs"] if x["id"] == log_id)
        assert log["rows_read"] == q["rows"]["read"] and log["grid_points"] == len(table)


def test_bom_crlf_and_plain_files_give_the_same_table(tmp_path, vehicle, signals):
    tables = []
    for i, (bom, crlf) in enumerate([(False, False), (True, False), (False, True), (True, True)]):
        path = h.write_csv(tmp_path / f"v{i}.csv", signals, bom=bom, crlf=crlf)
        table, q = cleaned(path, vehicle)
        assert q["metadata_lines"] == h.METADATA
        tables.append(table)
    for t in tables[1:]:
        pd.testing.assert_frame_equal(t, tables[0])


def test_values_on_the_grid_follow_the_raw_samples(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=3, drop_fraction=0.0)
    table, _ = cleaned(h.write_csv(tmp_path / "x.csv", cols), vehicle)
    for c in ("vehicle_speed_kmh", "battery_voltage_V", "battery_soc_pct"):
        expect = np.interp(table["time_s"], cols["time_s"], cols[c])
        assert np.allclose(table[c], expect, atol=1e-9), c
    # the lockup clutch holds the previous value
    idx = np.searchsorted(cols["time_s"], table["time_s"] + 1e-9, side="right") - 1
    assert np.array_equal(table["lockup_clutch"].to_numpy(), cols["lockup_clutch"][idx])


def test_extra_columns_are_carried_through(tmp_path, vehicle, signals):
    n = len(signals["time_s"])
    extra = {"hydraulic_pressure_bar": np.linspace(100.0, 200.0, n), "mode": np.where(np.arange(n) < n // 2, "tram", "drill")}
    path = h.write_csv(tmp_path / "x.csv", signals, extra=extra)
    table, q = cleaned(path, vehicle)
    assert q["columns"]["extra_carried_through"] == ["hydraulic_pressure_bar", "mode"]
    expect = np.interp(table["time_s"], signals["time_s"], extra["hydraulic_pressure_bar"])
    assert np.allclose(table["hydraulic_pressure_bar"], expect)
    assert set(table["mode"]) == {"tram", "drill"}
    assert table["mode"].iloc[0] == "tram" and table["mode"].iloc[-1] == "drill"


def test_optional_columns_may_be_absent(tmp_path, vehicle, signals):
    path = h.write_csv(tmp_path / "x.csv", signals, columns=h.REQUIRED)
    table, q = cleaned(path, vehicle)
    assert q["columns"]["optional_absent"] == ["wheel_speed_rpm", "grade_pct", "ambient_temp_C"]
    assert "wheel_speed_rpm" not in table
    assert q["unit_checks"]["vehicle_speed_kmh"]["reference"].startswith("motor_speed_rpm")
    assert q["unit_checks"]["vehicle_speed_kmh"]["status"] == "ok"


def test_empty_cells_are_interpolated_and_counted(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=4, drop_fraction=0.0)
    rows = (100, 101, 200)
    empty = tuple((r, "battery_voltage_V") for r in rows) + ((150, "lockup_clutch"),)
    table, q = cleaned(h.write_csv(tmp_path / "x.csv", cols, empty=empty), vehicle)
    assert q["signals"]["battery_voltage_V"]["empty_cells"] == 3
    assert q["signals"]["lockup_clutch"]["empty_cells"] == 1
    assert q["signals"]["motor_torque_Nm"]["empty_cells"] == 0
    assert q["totals"]["empty_cells"] == 4
    t = table["time_s"].to_numpy()
    v = table["battery_voltage_V"].to_numpy()
    assert np.isfinite(v).all()
    keep = np.ones(len(cols["time_s"]), dtype=bool)
    keep[list(rows)] = False
    assert np.allclose(v, np.interp(t, cols["time_s"][keep], cols["battery_voltage_V"][keep]))
    filled = table["filled_battery_voltage_V"].to_numpy()
    assert filled.sum() == q["signals"]["battery_voltage_V"]["grid_points_interpolated"] > 0
    near = (t > cols["time_s"][99]) & (t < cols["time_s"][102])
    assert filled[near].all() and not filled[t < cols["time_s"][90]].any()
    assert table["filled_lockup_clutch"].sum() >= 1
    assert not table["filled_motor_torque_Nm"].any()


def test_a_short_gap_is_interpolated(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=5, drop_fraction=0.0)
    t = cols["time_s"]
    keep = ~((t > 12.0) & (t < 12.8))  # about 0.9 s without rows, below max_gap_s = 1 s
    cols = {c: x[keep] for c, x in cols.items()}
    table, q = cleaned(h.write_csv(tmp_path / "x.csv", cols), vehicle)
    assert q["segments"]["count"] == 1 and (table["segment"] == 0).all()
    gaps = [g for g in q["gaps"]["listed"] if g["duration_s"] > 0.5]
    assert len(gaps) == 1
    g = gaps[0]
    assert g["handling"] == "interpolated"
    i = int(np.flatnonzero(cols["time_s"] > 12.0)[0])
    assert g["start_s"] == cols["time_s"][i - 1] and g["end_s"] == cols["time_s"][i]
    assert g["after"] == {"line": FIRST_DATA_LINE + i - 1} and g["before"] == {"line": FIRST_DATA_LINE + i}
    inside = (table["time_s"] > g["start_s"]) & (table["time_s"] < g["end_s"])
    assert inside.sum() == g["grid_points_interpolated"] >= 7
    assert table.loc[inside, "in_gap"].all()
    assert table.loc[inside, "filled_battery_current_A"].all()
    lin = np.interp(table.loc[inside, "time_s"], [g["start_s"], g["end_s"]],
                    [cols["battery_soc_pct"][i - 1], cols["battery_soc_pct"][i]])
    assert np.allclose(table.loc[inside, "battery_soc_pct"], lin)


def test_a_long_gap_splits_the_log_into_segments(tmp_path, vehicle):
    cols = h.make_signals(duration_s=40.0, seed=6, drop_fraction=0.0)
    t = cols["time_s"]
    keep = ~((t > 10.0) & (t < 13.0)) & ~((t > 25.0) & (t < 27.0))
    cols = {c: x[keep] for c, x in cols.items()}
    table, q = cleaned(h.write_csv(tmp_path / "x.csv", cols), vehicle)
    assert q["segments"]["count"] == 3
    assert q["gaps"]["segment_splits"] == 2
    assert list(np.unique(table["segment"])) == [0, 1, 2]
    assert np.all(np.diff(table["segment"]) >= 0)
    tg = table["time_s"].to_numpy()
    assert on_grid(tg, 0.0, 10.0)
    splits = [g for g in q["gaps"]["listed"] if g["handling"] == "segment split"]
    assert len(splits) == 2
    omitted = 0
    for g in splits:
        assert not ((tg > g["start_s"]) & (tg < g["end_s"])).any(), "grid points invented inside a long gap"
        expect = math.ceil(g["end_s"] * 10 - 1e-6) - math.floor(g["start_s"] * 10 + 1e-6) - 1
        assert g["grid_points_omitted"] == expect
        omitted += expect
    assert q["grid"]["positions_omitted_in_long_gaps"] == omitted
    # grid positions of the whole span = points in the table + positions left out in the long gaps
    assert len(tg) + omitted == round(tg[-1] * 10) + 1
    for s in q["segments"]["list"]:
        seg = table[table["segment"] == s["segment"]]
        assert len(seg) == s["grid_points"]
        assert seg["time_s"].iloc[0] >= s["start_s"] - 1e-9 and seg["time_s"].iloc[-1] <= s["end_s"] + 1e-9
        assert np.allclose(np.diff(seg["time_s"]), 0.1)
    assert sum(s["rows"] for s in q["segments"]["list"]) == q["rows"]["kept"]
    # the same log with max_gap_s = 5 s is interpolated across both gaps instead
    table5, q5 = cleaned(tmp_path / "x.csv", vehicle, max_gap_s=5.0)
    assert q5["segments"]["count"] == 1 and q5["gaps"]["segment_splits"] == 0
    assert len(table5) == round(tg[-1] * 10) + 1


def test_missing_values_longer_than_max_gap_are_left_empty_and_counted(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=8, drop_fraction=0.0)
    rows = np.flatnonzero((cols["time_s"] > 10.0) & (cols["time_s"] < 13.0))
    empty = tuple((int(r), "battery_temp_C") for r in rows)
    table, q = cleaned(h.write_csv(tmp_path / "x.csv", cols, empty=empty), vehicle)
    missing = table["battery_temp_C"].isna()
    assert missing.sum() == q["signals"]["battery_temp_C"]["grid_points_missing"] > 20
    assert q["totals"]["grid_points_missing"] == missing.sum()
    assert not table.loc[missing, "filled_battery_temp_C"].any()
    assert q["segments"]["count"] == 1  # the other signals are there: no segment break


def test_duplicate_rows(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=9, drop_fraction=0.0)
    idx = np.arange(len(cols["time_s"]))
    order = np.sort(np.concatenate([idx, [50, 50, 120]]))  # row 50 three times, row 120 twice
    dup = {c: x[order].copy() for c, x in cols.items()}
    # one more copy of row 200 with a different voltage: same time stamp, conflicting values
    k = int(np.flatnonzero(order == 200)[0])
    dup = {c: np.insert(x, k + 1, x[k]) for c, x in dup.items()}
    dup["battery_voltage_V"][k + 1] += 5.0
    path = h.write_csv(tmp_path / "x.csv", dup)
    table, q = cleaned(path, vehicle)
    r = q["rows"]
    assert r["read"] == len(cols["time_s"]) + 4
    assert r["exact_duplicates_removed"] == 3
    assert r["conflicting_duplicates_removed"] == 1
    assert r["kept"] == len(cols["time_s"])
    assert r["read"] == r["kept"] + r["exact_duplicates_removed"] + r["conflicting_duplicates_removed"]
    listed = q["conflicting_duplicates"]["listed"]
    assert listed == [{"time_s": float(cols["time_s"][200]), "kept": {"line": FIRST_DATA_LINE + k},
                       "dropped": {"line": FIRST_DATA_LINE + k + 1}}]
    clean_table, _ = cleaned(h.write_csv(tmp_path / "clean.csv", cols), vehicle)
    pd.testing.assert_frame_equal(table, clean_table)  # the first of the conflicting rows is kept


def test_outliers_are_flagged_counted_and_kept(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=10, drop_fraction=0.0)
    spike, far = 100, 200
    cols["battery_voltage_V"][spike] += 115.0    # a one-sample spike, within the range
    cols["vehicle_speed_kmh"][far] = 80.0        # out of range for a 13 km/h rig (and a spike)
    table, q = cleaned(h.write_csv(tmp_path / "x.csv", cols), vehicle)
    vq = q["signals"]["battery_voltage_V"]["outliers"]
    assert vq["samples_after_implausible_jump"] == 1 and vq["samples_out_of_range"] == 0
    sq = q["signals"]["vehicle_speed_kmh"]["outliers"]
    assert sq["samples_out_of_range"] == 1
    assert q["totals"]["outlier_samples"] == 2
    t = table["time_s"].to_numpy()
    ts = cols["time_s"][spike]
    flagged = table["outlier_battery_voltage_V"].to_numpy()
    assert flagged.sum() == vq["grid_points_flagged"] >= 1
    assert np.all(np.abs(t[flagged] - ts) < 0.2)  # only the grid points next to the spike
    # kept: the grid value next to the spike is made from it
    i = int(np.argmin(np.abs(t - ts)))
    assert table["battery_voltage_V"].iloc[i] > np.interp(t[i], cols["time_s"], cols["battery_voltage_V"]) - 1e-6
    assert table["battery_voltage_V"].max() > 700  # the spike is kept
    assert table["vehicle_speed_kmh"].max() > 13
    assert q["outlier_rules"]["vehicle_speed_kmh"]["max"] == pytest.approx(19.5)


def test_a_step_flags_one_sample_and_grade_steps_are_not_outliers(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=11, drop_fraction=0.0)
    n = len(cols["time_s"])
    cols["battery_soc_pct"][150:] += 3.0   # a BMS recalibration: one step
    cols["grade_pct"] = np.where(np.arange(n) < 100, 0.0, 14.0)  # survey grade: piecewise constant
    _, q = cleaned(h.write_csv(tmp_path / "x.csv", cols), vehicle)
    assert q["signals"]["battery_soc_pct"]["outliers"]["samples_after_implausible_jump"] == 1
    assert q["signals"]["grade_pct"]["outliers"]["samples_after_implausible_jump"] == 0


def test_a_100_hz_log_is_resampled_to_the_10_hz_grid(tmp_path, vehicle):
    cols = h.make_signals(duration_s=20.0, rate_hz=100.0, seed=12)
    table, q = cleaned(h.write_csv(tmp_path / "x.csv", cols), vehicle)
    assert q["time"]["raw_rate_hz"] == pytest.approx(100.0, rel=0.05)
    assert len(table) == math.floor(cols["time_s"][-1] * 10 + 1e-6) + 1
    assert on_grid(table["time_s"].to_numpy(), 0.0, 10.0)
    table20, _ = cleaned(tmp_path / "x.csv", vehicle, grid_hz=20.0)
    assert np.allclose(np.diff(table20["time_s"]), 0.05)


def test_the_grid_starts_at_the_first_sample(tmp_path, vehicle, signals):
    cols = {c: x.copy() for c, x in signals.items()}
    cols["time_s"] = np.round(cols["time_s"] + 1000.037, 3)
    table, q = cleaned(h.write_csv(tmp_path / "x.csv", cols), vehicle)
    assert table["time_s"].iloc[0] == pytest.approx(1000.037)
    assert on_grid(table["time_s"].to_numpy(), 1000.037, 10.0)
    assert q["grid"]["start_s"] == pytest.approx(1000.037)


def test_clean_log_takes_a_data_frame(vehicle, signals):
    table, q = clean_log(pd.DataFrame(signals), vehicle)
    assert q["source_format"] == "frame" and len(table) > 500
    with pytest.raises(IngestError, match="time goes backwards"):
        clean_log(pd.DataFrame(signals).iloc[::-1], vehicle)


def test_outputs_are_byte_stable(tmp_path):
    raw = h.make_raw_dir(tmp_path / "raw")
    ingest(raw, tmp_path / "a", h.VEHICLES_DIR)
    ingest(raw, tmp_path / "b", h.VEHICLES_DIR)
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir())
    assert len(names) == 6
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_an_empty_manifest_writes_nothing(tmp_path):
    raw = tmp_path / "raw"
    h.write_manifest(raw, [])
    summary = ingest(raw, tmp_path / "out", h.VEHICLES_DIR)
    assert summary["logs"] == [] and not (tmp_path / "out").exists()


# ============================================================================ 2. errors: manifest

def manifest_error(raw, vehicles_dir=h.VEHICLES_DIR) -> IngestError:
    with pytest.raises(IngestError) as exc:
        read_manifest(raw, vehicles_dir)
    err = exc.value
    assert err.file == str(raw / "manifest.yaml")
    assert str(err).startswith(f"{raw / 'manifest.yaml'}: ") and "\n" not in str(err)
    return err


@pytest.fixture
def raw_dir(tmp_path):
    return h.make_raw_dir(tmp_path / "raw", {"a": h.csv_bytes(h.make_signals(duration_s=10.0))})


def test_manifest_not_found(tmp_path):
    (tmp_path / "raw").mkdir()
    err = manifest_error(tmp_path / "raw")
    assert "file not found" in str(err) and "format_version 1" in str(err)


def test_raw_dir_not_a_directory(tmp_path):
    with pytest.raises(IngestError, match="not a directory"):
        read_manifest(tmp_path / "nope", h.VEHICLES_DIR)


def test_unknown_format_version(raw_dir):
    h.write_manifest(raw_dir, [h.entry("a")], format_version=2)
    err = manifest_error(raw_dir)
    assert "unknown format_version 2" in str(err) and "format_version 1" in str(err)


def test_format_version_missing(raw_dir):
    (raw_dir / "manifest.yaml").write_text("logs: []\n")
    assert "required key 'format_version' is missing" in str(manifest_error(raw_dir))


def test_duplicate_log_id(raw_dir):
    h.write_manifest(raw_dir, [h.entry("a"), h.entry("b", file="a.csv"), h.entry("a")])
    err = manifest_error(raw_dir)
    assert err.entry == "logs[2] (id 'a')"
    assert "logs[2] (id 'a'): duplicate id 'a' (also logs[0])" in str(err)


@pytest.mark.parametrize("bad_id", ["a b", "x/y", "-lead", "", "ü"])
def test_bad_id_characters(raw_dir, bad_id):
    h.write_manifest(raw_dir, [h.entry(bad_id, file="a.csv")])
    err = manifest_error(raw_dir)
    assert "logs[0]" in str(err) and "expected letters, digits, '-' and '_'" in str(err)


def test_log_file_not_found(raw_dir):
    h.write_manifest(raw_dir, [h.entry("a"), h.entry("b")])
    err = manifest_error(raw_dir)
    assert f"logs[1] (id 'b'): file 'b.csv' not found in {raw_dir}" in str(err)


def test_log_file_of_unknown_type(raw_dir):
    (raw_dir / "a.xlsx").write_bytes(b"x")
    h.write_manifest(raw_dir, [h.entry("a", file="a.xlsx")])
    assert "expected a .csv or .mf4 file" in str(manifest_error(raw_dir))


def test_vehicle_file_not_found(raw_dir):
    h.write_manifest(raw_dir, [h.entry("a", vehicle="tractor")])
    err = manifest_error(raw_dir)
    assert "logs[0] (id 'a'): vehicle 'tractor'" in str(err)
    assert str(h.VEHICLES_DIR / "tractor.yaml") in str(err) and "not found" in str(err)
    assert "known vehicles: arbitrary_vehicle, boomer, test_vehicle" in str(err)


def test_vehicle_file_that_does_not_load(raw_dir, tmp_path):
    vdir = tmp_path / "vehicles"
    vdir.mkdir()
    (vdir / "test_vehicle.yaml").write_text("name: x\n")
    err = manifest_error(raw_dir, vdir)
    assert "vehicle 'test_vehicle' does not load" in str(err) and "required key is missing" in str(err)


@pytest.mark.parametrize("key", ["id", "file", "vehicle", "description"])
def test_missing_key(raw_dir, key):
    e = h.entry("a")
    del e[key]
    h.write_manifest(raw_dir, [e])
    err = manifest_error(raw_dir)
    assert f"required key '{key}' is missing" in str(err) and "logs[0]" in str(err)


def test_unknown_key_in_an_entry(raw_dir):
    h.write_manifest(raw_dir, [h.entry("a", ambient_temp=12)])
    err = manifest_error(raw_dir)
    assert "unknown key 'ambient_temp'" in str(err) and "ambient_temp_C" in str(err)


def test_ambient_temperature_in_kelvin(raw_dir):
    h.write_manifest(raw_dir, [h.entry("a", ambient_temp_C=285.15)])
    err = manifest_error(raw_dir)
    assert "ambient_temp_C: expected -60 to 70 degC, got 285.15" in str(err)
    assert err.hint == "looks like kelvin (subtract 273.15)"


def test_manifest_not_yaml(raw_dir):
    (raw_dir / "manifest.yaml").write_text("format_version: 1\nlogs: [\n")
    assert "not valid YAML" in str(manifest_error(raw_dir))


def test_manifest_entries_are_read(raw_dir):
    (entry,) = read_manifest(raw_dir, h.VEHICLES_DIR)
    assert entry.id == "a" and entry.file == raw_dir / "a.csv" and entry.vehicle.name == "test_vehicle"
    assert entry.ambient_temp_C == 12.0 and entry.description == "synthetic log a"


# ============================================================================ 2. errors: the log file

def test_empty_file(tmp_path):
    for name, data in (("zero.csv", b""), ("bom.csv", b"\xef\xbb\xbf\r\n  \n")):
        path = tmp_path / name
        path.write_bytes(data)
        err = log_error(path)
        assert "the file is empty" in str(err) and "header row" in str(err)


def test_only_metadata_no_header(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("# logger: x\n# vehicle: y\n")
    err = log_error(path)
    assert "no header row after 2 metadata line(s)" in str(err)


def test_header_only_no_data(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("# logger: x\n" + ",".join(h.COLUMNS) + "\n\n")
    err = log_error(path)
    assert err.line == 2 and "no data rows after the header" in str(err)


def test_missing_required_column(tmp_path, signals):
    cols = [c for c in h.COLUMNS if c != "battery_current_A"]
    err = log_error(h.write_csv(tmp_path / "x.csv", signals, columns=cols))
    assert err.line == len(h.METADATA) + 1 and err.hint is None
    assert "missing required column 'battery_current_A'" in str(err)
    assert "found: " + ", ".join(cols) in str(err)


def test_missing_columns_with_a_near_miss_get_a_hint(tmp_path, signals):
    cols = dict(signals)
    cols["vehicle_speed_mps"] = cols.pop("vehicle_speed_kmh") / 3.6
    cols["Battery_temp_C"] = cols.pop("battery_temp_C")
    err = log_error(h.write_csv(tmp_path / "x.csv", cols))
    assert "missing required columns 'vehicle_speed_kmh', 'battery_temp_C'" in str(err)
    assert "found 'vehicle_speed_mps': the column must be named 'vehicle_speed_kmh' and hold km/h" in err.hint
    assert "'Battery_temp_C' differs from 'battery_temp_C' only in case" in err.hint


def test_semicolon_separated_file(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text(";".join(h.COLUMNS) + "\n" + ";".join("1" for _ in h.COLUMNS) + "\n")
    err = log_error(path)
    assert "separated by ';'" in err.hint


def test_duplicate_column_name(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text(",".join(h.COLUMNS + ("grade_pct",)) + "\n")
    err = log_error(path)
    assert err.line == 1 and "column 'grade_pct' appears twice in the header (fields 11 and 13)" in str(err)


def test_reserved_column_name(tmp_path, signals):
    n = len(signals["time_s"])
    err = log_error(h.write_csv(tmp_path / "x.csv", signals, extra={"segment": np.zeros(n)}))
    assert "column 'segment' uses a name ingest reserves" in str(err)


@pytest.mark.parametrize("bom,crlf", [(False, False), (True, True)])
def test_non_numeric_cell(tmp_path, signals, bom, crlf):
    data = replace_cell(h.csv_bytes(signals), 12, "battery_voltage_V", "abc")
    if crlf:
        data = data.replace(b"\n", b"\r\n")
    path = tmp_path / "x.csv"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + data)
    err = log_error(path)
    line = FIRST_DATA_LINE + 12
    assert str(err) == f"{path}: line {line}, column 'battery_voltage_V': expected a number, got 'abc'"
    assert (err.line, err.column) == (line, "battery_voltage_V")


def test_non_numeric_cell_after_empty_lines(tmp_path, signals):
    data = replace_cell(h.csv_bytes(signals), 30, "motor_torque_Nm", "12,5")
    lines = data.split(b"\n")
    lines.insert(FIRST_DATA_LINE - 1 + 5, b"")  # an empty line before row 5 (pyarrow skips it)
    path = tmp_path / "x.csv"
    path.write_bytes(b"\n".join(lines))
    err = log_error(path)
    # '12,5' splits into two fields: the row has one field too many
    assert err.line == FIRST_DATA_LINE + 31
    assert "expected 12 comma-separated fields" in str(err) and "got 13" in str(err)
    assert "decimal comma" in err.hint


def test_decimal_comma_in_a_quoted_cell(tmp_path, signals):
    path = tmp_path / "x.csv"
    path.write_bytes(replace_cell(h.csv_bytes(signals), 3, "battery_current_A", '"12,5"'))
    err = log_error(path)
    assert (err.line, err.column) == (FIRST_DATA_LINE + 3, "battery_current_A")
    assert "expected a number, got '12,5'" in str(err) and err.hint == "the decimal mark must be '.'"


@pytest.mark.parametrize("text", ["nan", "inf", "-Infinity"])
def test_non_finite_numbers(tmp_path, signals, text):
    path = tmp_path / "x.csv"
    path.write_bytes(replace_cell(h.csv_bytes(signals), 7, "motor_speed_rpm", text))
    err = log_error(path)
    assert (err.line, err.column) == (FIRST_DATA_LINE + 7, "motor_speed_rpm")
    assert "expected a number" in str(err) and repr(text) in str(err)


def test_a_cell_of_spaces_counts_as_empty(tmp_path, vehicle, signals):
    path = tmp_path / "x.csv"
    path.write_bytes(replace_cell(h.csv_bytes(signals), 7, "motor_speed_rpm", "   "))
    _, q = cleaned(path, vehicle)
    assert q["signals"]["motor_speed_rpm"]["empty_cells"] == 1


def test_time_going_backwards(tmp_path, signals):
    cols = {c: x.copy() for c, x in signals.items()}
    cols["time_s"][40] = cols["time_s"][38] - 0.05
    err = log_error(h.write_csv(tmp_path / "x.csv", cols))
    assert (err.line, err.column) == (FIRST_DATA_LINE + 40, "time_s")
    assert f"time goes backwards: {cols['time_s'][40]:.6g} s after {cols['time_s'][39]:.6g} s on line " \
           f"{FIRST_DATA_LINE + 39}" in str(err)


def test_empty_time_cell(tmp_path, signals):
    err = log_error(h.write_csv(tmp_path / "x.csv", signals, empty=((9, "time_s"),)))
    assert (err.line, err.column) == (FIRST_DATA_LINE + 9, "time_s")
    assert "expected a time stamp (s), got an empty cell" in str(err)


def test_lockup_clutch_not_0_or_1(tmp_path, signals):
    cols = {c: x.copy() for c, x in signals.items()}
    cols["lockup_clutch"][25] = 0.5
    err = log_error(h.write_csv(tmp_path / "x.csv", cols))
    assert (err.line, err.column) == (FIRST_DATA_LINE + 25, "lockup_clutch")
    assert "expected 0 or 1 (1 = lockup clutch engaged), got 0.5" in str(err)


def test_truncated_file(tmp_path, signals):
    data = h.csv_bytes(signals)
    path = tmp_path / "x.csv"
    path.write_bytes(data[: data.rindex(b",", 0, len(data) - 30)])
    err = log_error(path)
    n_rows = len(signals["time_s"])
    assert err.line == FIRST_DATA_LINE + n_rows - 1
    assert "expected 12 comma-separated fields" in str(err)
    assert err.hint == "the file looks truncated (the last line is incomplete)"


def test_comment_line_after_the_header(tmp_path, signals):
    lines = h.csv_bytes(signals).split(b"\n")
    lines.insert(FIRST_DATA_LINE + 9, b"# pause")
    path = tmp_path / "x.csv"
    path.write_bytes(b"\n".join(lines))
    err = log_error(path)
    assert err.line == FIRST_DATA_LINE + 10 and "a '#' line after the header row" in str(err)
    assert err.hint == "metadata lines must come before the header row"


def test_not_utf8(tmp_path, signals):
    path = tmp_path / "x.csv"
    path.write_bytes(replace_cell(h.csv_bytes(signals), 4, "grade_pct", "1\xb0").replace("\xb0".encode(), b"\xb0"))
    data = h.csv_bytes(signals).replace(b"# vehicle: test_vehicle", b"# vehicle: t\xe9st")
    path.write_bytes(data)
    err = log_error(path)
    assert err.line == 2 and "not UTF-8 text (byte 0xe9)" in str(err)
    path.write_text(h.csv_bytes(signals).decode(), encoding="utf-16")
    assert "UTF-16" in str(log_error(path))


def test_a_single_row(tmp_path, signals):
    cols = {c: x[:1] for c, x in signals.items()}
    err = log_error(h.write_csv(tmp_path / "x.csv", cols))
    assert "only 1 distinct time stamp(s)" in str(err) and "expected at least two samples" in str(err)


def test_required_column_without_values(tmp_path, signals):
    n = len(signals["time_s"])
    err = log_error(h.write_csv(tmp_path / "x.csv", signals, empty=tuple((i, "battery_soc_pct") for i in range(n))))
    assert err.column == "battery_soc_pct" and "no values (every cell is empty)" in str(err)


def test_time_in_milliseconds(tmp_path, signals):
    cols = {c: x.copy() for c, x in signals.items()}
    cols["time_s"] = np.round(cols["time_s"] * 1000.0)
    err = log_error(h.write_csv(tmp_path / "x.csv", cols))
    assert err.column == "time_s" and "median sampling interval" in str(err)
    assert err.hint == "time_s looks like milliseconds (divide by 1000)"


# ============================================================================ 2. errors: units

@pytest.mark.parametrize("column,scale,offset,hint,message", [
    ("battery_voltage_V", 1 / 192, 0.0, "looks like a cell voltage",
     "pack voltage implausible for vehicle 'test_vehicle': median 3."),
    ("battery_voltage_V", 1000.0, 0.0, "looks like millivolts", "expected 480-701 V (192 cells in series x 2.5-3.65 V)"),
    ("battery_soc_pct", 0.01, 0.0, "looks like a fraction 0-1 (multiply by 100)", "expected percent (0-100)"),
    ("battery_temp_C", 1.0, 273.15, "looks like kelvin (subtract 273.15)", "degC is implausible"),
    ("ambient_temp_C", 1.0, 273.15, "looks like kelvin (subtract 273.15)", "degC is implausible"),
    ("vehicle_speed_kmh", 1 / 3.6, 0.0, "vehicle_speed_kmh looks like m/s (multiply by 3.6)",
     "x the speed from wheel_speed_rpm"),
    ("motor_speed_rpm", 1 / 9.549297, 0.0, "motor_speed_rpm looks like rad/s", "x wheel_speed_rpm x the total ratio 49"),
    ("wheel_speed_rpm", 1 / 9.549297, 0.0, "wheel_speed_rpm looks like rad/s", "x the speed from wheel_speed_rpm"),
])
def test_unit_mistakes_get_a_hint(tmp_path, signals, column, scale, offset, hint, message):
    cols = {c: x.copy() for c, x in signals.items()}
    cols[column] = np.round(cols[column] * scale + offset, 6)
    err = log_error(h.write_csv(tmp_path / "x.csv", cols))
    assert hint in err.hint
    assert message in str(err)
    assert err.line is None
    expect_col = "vehicle_speed_kmh" if column == "wheel_speed_rpm" and "wheel" not in hint else column
    assert err.column == expect_col
    assert f"; hint: {err.hint}" in str(err)


@pytest.mark.parametrize("column,scale,hint", [
    ("vehicle_speed_kmh", 1 / 3.6, "vehicle_speed_kmh looks like m/s (multiply by 3.6)"),
    ("motor_speed_rpm", 1 / 9.549297, "motor_speed_rpm looks like rad/s"),
])
def test_speed_units_without_wheel_speed_use_the_motor_and_the_ratio(tmp_path, signals, column, scale, hint):
    cols = {c: x.copy() for c, x in signals.items()}
    cols[column] = np.round(cols[column] * scale, 6)
    err = log_error(h.write_csv(tmp_path / "x.csv", cols, columns=h.REQUIRED))
    assert hint in err.hint
    assert "x the speed from motor_speed_rpm (total ratio 49, wheel radius 0.6 m) while the lockup clutch is " \
           "engaged" in str(err)


def test_a_standstill_log_with_noisy_speed_sensors_is_not_a_unit_error(tmp_path, vehicle, signals):
    """A bench log (the vehicle stands; its speed sensors give noise about zero) has no motion to
    check the speed units on: the checks are skipped, not failed (synthetic signals)."""
    rng = np.random.default_rng(3)
    cols = {c: x.copy() for c, x in signals.items()}
    n = len(cols["vehicle_speed_kmh"])
    cols["vehicle_speed_kmh"] = np.round(rng.normal(0.0, 0.05, n), 3)
    cols["wheel_speed_rpm"] = np.round(rng.normal(0.0, 0.15, n), 3)
    cols["motor_speed_rpm"] = np.round(rng.normal(0.0, 2.0, n), 2)
    cols["lockup_clutch"] = np.ones(n)
    table, quality = cleaned(h.write_csv(tmp_path / "bench.csv", cols), vehicle)
    checks = quality["unit_checks"]
    assert checks["vehicle_speed_kmh"]["status"].startswith("skipped")
    assert checks["motor_speed_rpm"]["status"].startswith("skipped")
    # the same noise on a moving log does not hide a unit mistake
    moving = {c: x.copy() for c, x in signals.items()}
    moving["vehicle_speed_kmh"] = np.round(moving["vehicle_speed_kmh"] / 3.6 + rng.normal(0.0, 0.05, n), 3)
    assert "looks like m/s" in log_error(h.write_csv(tmp_path / "m.csv", moving)).hint


def test_a_log_checked_against_the_wrong_vehicle(tmp_path, vehicle, signals):
    from rigenergy.parameters.vehicle import with_values

    other = with_values(vehicle, {"wheel_radius_m": 1.2})  # e.g. the manifest names the wrong vehicle
    err = log_error(h.write_csv(tmp_path / "x.csv", signals), other)
    assert "vehicle_speed_kmh is 0.5 x the speed from wheel_speed_rpm (wheel radius 1.2 m)" in str(err)
    assert err.hint == "check both units and the vehicle's wheel_radius_m (1.2 m)"


# ============================================================================ 3. nothing written on error

def test_nothing_is_written_if_any_log_is_bad(tmp_path):
    good = h.csv_bytes(h.make_signals(duration_s=20.0, seed=1))
    bad = replace_cell(good, 5, "battery_soc_pct", "n/a")
    raw = h.make_raw_dir(tmp_path / "raw", {"good": good, "bad": bad})
    with pytest.raises(IngestError) as exc:
        ingest(raw, tmp_path / "out", h.VEHICLES_DIR, figures_dir=tmp_path / "figures")
    assert str(exc.value).startswith(f"{raw / 'bad.csv'}: line {FIRST_DATA_LINE + 5}, column 'battery_soc_pct'")
    assert not (tmp_path / "out").exists() and not (tmp_path / "figures").exists()


def test_existing_outputs_survive_a_failed_run(tmp_path):
    raw = h.make_raw_dir(tmp_path / "raw", {"a": h.csv_bytes(h.make_signals(duration_s=20.0, seed=1))})
    ingest(raw, tmp_path / "out", h.VEHICLES_DIR)
    before = {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()}
    (raw / "a.csv").write_bytes(b"")
    with pytest.raises(IngestError, match="the file is empty"):
        ingest(raw, tmp_path / "out", h.VEHICLES_DIR)
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == before


def test_a_failure_while_writing_leaves_no_partial_output(tmp_path, monkeypatch):
    import rigenergy.study.ingest.stage as stage

    raw = h.make_raw_dir(tmp_path / "raw")
    calls = []

    def failing_save(fig, path):
        calls.append(path)
        if len(calls) == 2:  # the second log's figure: the first log's files are already written
            raise OSError("disk full")
        return real_save(fig, path)

    real_save = stage.save_figure
    monkeypatch.setattr(stage, "save_figure", failing_save)
    with pytest.raises(OSError, match="disk full"):
        ingest(raw, tmp_path / "out", h.VEHICLES_DIR)
    assert list((tmp_path / "out").iterdir()) == []  # no table, no record, no staging directory


# ============================================================================ 4. command line

def test_cli_ingest(tmp_path, capsys):
    raw = h.make_raw_dir(tmp_path / "raw")
    code = main(["ingest", "--raw", str(raw), "--out", str(tmp_path / "out"), "--vehicles", str(h.VEHICLES_DIR),
                 "--figures", str(tmp_path / "fig")])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert [x["id"] for x in summary["logs"]] == ["drive-a", "drive_b"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "drive-a.parquet", "drive-a.quality.json", "drive_b.parquet", "drive_b.quality.json"]
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == ["drive-a_quality.png", "drive_b_quality.png"]


def test_cli_ingest_figures_default_to_out_and_grid_option(tmp_path, capsys):
    raw = h.make_raw_dir(tmp_path / "raw", {"a": h.csv_bytes(h.make_signals(duration_s=10.0))})
    assert main(["ingest", "--raw", str(raw), "--out", str(tmp_path / "out"), "--vehicles", str(h.VEHICLES_DIR),
                 "--grid-hz", "5"]) == 0
    capsys.readouterr()
    assert (tmp_path / "out" / "a_quality.png").is_file()
    table = pd.read_parquet(tmp_path / "out" / "a.parquet")
    assert np.allclose(np.diff(table["time_s"]), 0.2)


def test_cli_ingest_bad_input(tmp_path, capsys):
    good = h.csv_bytes(h.make_signals(duration_s=20.0, seed=1))
    raw = h.make_raw_dir(tmp_path / "raw", {"a": good, "b": replace_cell(good, 2, "time_s", "")})
    code = main(["ingest", "--raw", str(raw), "--out", str(tmp_path / "out"), "--vehicles", str(h.VEHICLES_DIR)])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err == f"rigenergy: error: {raw / 'b.csv'}: line {FIRST_DATA_LINE + 2}, column 'time_s': " \
                  "expected a time stamp (s), got an empty cell\n"
    assert not (tmp_path / "out").exists()


def test_cli_ingest_bad_setting(tmp_path, capsys):
    raw = h.make_raw_dir(tmp_path / "raw")
    assert main(["ingest", "--raw", str(raw), "--out", str(tmp_path / "out"), "--max-gap-s", "-1"]) == 2
    assert "max_gap_s" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_console_script_exit_status(tmp_path):
    exe = Path(sys.executable).parent / "rigenergy"
    h.write_manifest(tmp_path / "raw", [h.entry("a")])
    proc = subprocess.run([str(exe), "ingest", "--raw", str(tmp_path / "raw"), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2
    assert proc.stderr.startswith("rigenergy: error: ") and proc.stderr.count("\n") == 1
    assert "file 'a.csv' not found" in proc.stderr


# ============================================================================ 4. MF4

def test_mf4_round_trip(tmp_path, vehicle):
    cols = h.make_signals(duration_s=30.0, seed=13)
    cols["battery_voltage_V"][[20, 21]] = np.nan
    mf4 = h.write_mf4(tmp_path / "x.mf4", cols, comment="synthetic test logger 1.0\nserial 42")
    csv = h.write_csv(tmp_path / "x.csv", cols)
    t_mf4, q_mf4 = cleaned(mf4, vehicle)
    t_csv, q_csv = cleaned(csv, vehicle)
    assert q_mf4["source_format"] == "mf4"
    assert "# synthetic test logger 1.0" in q_mf4["metadata_lines"] and "# serial 42" in q_mf4["metadata_lines"]
    assert q_mf4["signals"]["battery_voltage_V"]["empty_cells"] == 2
    pd.testing.assert_frame_equal(t_mf4, t_csv)
    # and through the whole stage, named in a manifest
    raw = tmp_path / "raw"
    raw.mkdir()
    shutil.copy(mf4, raw / "x.mf4")
    h.write_manifest(raw, [h.entry("m", file="x.mf4")])
    ingest(raw, tmp_path / "out", h.VEHICLES_DIR)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "out" / "m.parquet"), t_csv)


def test_mf4_errors(tmp_path, signals):
    cols = {c: x for c, x in signals.items() if c != "motor_torque_Nm"}
    err = log_error(h.write_mf4(tmp_path / "a.mf4", cols))
    assert "missing required channel 'motor_torque_Nm'" in str(err) and "found: " in str(err)
    bad = {c: x.copy() for c, x in signals.items()}
    bad["lockup_clutch"][17] = 3.0
    err = log_error(h.write_mf4(tmp_path / "b.mf4", bad))
    assert (err.sample, err.column) == (17, "lockup_clutch") and "sample 17, column 'lockup_clutch'" in str(err)
    (tmp_path / "c.mf4").write_bytes(b"this is not an MDF file at all" * 10)
    assert "not a readable MDF4 file" in str(log_error(tmp_path / "c.mf4"))


# ============================================================================ 4. settings

def test_settings_from_config_match_the_defaults():
    config = yaml.safe_load((REPO / "config" / "config.yaml").read_text(encoding="utf-8"))
    assert IngestSettings.from_mapping(config["ingest"]) == IngestSettings()
    schema = yaml.safe_load((REPO / "src" / "rigenergy" / "io" / "schemas" / "config.schema.yaml").read_text(encoding="utf-8"))
    props = schema["properties"]["ingest"]["properties"]
    defaults = {k: v["default"] for k, v in props.items() if k not in ("raw_dir", "vehicles_dir")}
    assert IngestSettings(**defaults) == IngestSettings()


def test_bad_settings():
    with pytest.raises(ConfigError, match="unknown key"):
        IngestSettings.from_mapping({"grid_rate": 10})
    with pytest.raises(ConfigError, match="max_gap_s"):
        IngestSettings(max_gap_s=0.05)  # shorter than a grid period
    with pytest.raises(ConfigError, match="gap_factor"):
        IngestSettings(gap_factor=1.0)



def test_the_log_format_is_one_definition():
    assert set(REQUIRED).isdisjoint(OPTIONAL) and COLUMNS == REQUIRED + OPTIONAL
    assert set(QUANTITY) == set(COLUMNS)  # every column has its quantity and unit
    assert sorted(SIGNALS) == sorted(c for c in COLUMNS if c != "time_s")  # the cleaned table has every signal
    assert ID_PATTERN.match("tv-track_01") and not ID_PATTERN.match("-x") and not ID_PATTERN.match("a b")


def test_uniform_grid_splits_at_a_long_gap():
    t = np.array([0.0, 0.1, 0.21, 0.3, 0.55, 2.0, 2.1, 2.2])  # a short gap at 0.3-0.55, a long one at 0.55-2.0
    settings = IngestSettings()
    d = np.diff(t)
    grid = uniform_grid(t, d, float(np.median(d)), settings)
    assert np.allclose(grid.g, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 2.0, 2.1, 2.2])  # no grid point inside the long gap
    assert grid.seg_grid.tolist() == [0, 0, 0, 0, 0, 0, 1, 1, 1]
    assert grid.in_gap.tolist() == [False] * 4 + [True, True] + [False] * 3
    assert grid.starts.tolist() == [0, 5] and grid.ends.tolist() == [4, 7]


def test_ingest_stage_takes_the_config_mapping(tmp_path):
    raw = h.make_raw_dir(tmp_path / "raw", {"a": h.csv_bytes(h.make_signals(duration_s=10.0))})
    config = {"raw_dir": "ignored", "vehicles_dir": "ignored", "grid_hz": 5}
    summary = ingest_stage(raw, tmp_path / "out", h.VEHICLES_DIR, config, figures_dir=tmp_path / "fig")
    assert [x["id"] for x in summary["logs"]] == ["a"] and (tmp_path / "fig" / "a_quality.png").is_file()
    assert json.loads((tmp_path / "out" / "a.quality.json").read_text())["grid"]["rate_hz"] == 5
    with pytest.raises(ConfigError, match="key 'grid_rate': unknown key"):
        ingest_stage(raw, tmp_path / "out2", h.VEHICLES_DIR, {"grid_rate": 5})
    assert not (tmp_path / "out2").exists()

def test_raw_from_frame_checks_like_a_file(signals):
    df = pd.DataFrame(signals).drop(columns=["battery_temp_C"])
    with pytest.raises(IngestError, match="missing required column 'battery_temp_C'"):
        raw_from_frame(df)
    df = pd.DataFrame(signals).astype({"battery_temp_C": str})
    with pytest.raises(IngestError, match="expected numbers"):
        raw_from_frame(df)


# ============================================================================ 4. Snakemake

@pytest.mark.slow
def test_snakemake_ingest(tmp_path):
    snakemake = Path(sys.executable).parent / "snakemake"
    if not snakemake.is_file():
        pytest.skip("snakemake is not installed")
    repo = tmp_path / "repo"
    repo.mkdir()
    shutil.copy2(REPO / "Snakefile", repo / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("workflow", "config", "src"):
        shutil.copytree(REPO / name, repo / name, ignore=ignore)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")

    def run(*args, ok=True):
        proc = subprocess.run([str(snakemake), *args], cwd=repo, env=env, capture_output=True, text=True, timeout=600)
        out = proc.stdout + proc.stderr
        assert (proc.returncode == 0) == ok, out[-4000:]
        return out

    # no data/raw/manifest.yaml: nothing to ingest, and the workflow still builds its DAG
    run("--cores", "2", "ingest")
    assert not (repo / "results" / "logs").exists() or not list((repo / "results" / "logs").glob("*.parquet"))
    # the shipped raw logs (the config's later stages name their ids), else two synthetic ones
    shipped = REPO / "data" / "raw"
    if (shipped / "manifest.yaml").is_file():
        shutil.copytree(shipped, repo / "data" / "raw")
    else:
        h.make_raw_dir(repo / "data" / "raw", {"tv-a": h.csv_bytes(h.make_signals(duration_s=20.0, seed=1)),
                                               "tv-b": h.csv_bytes(h.make_signals(duration_s=20.0, seed=2))})
    ids = [e["id"] for e in yaml.safe_load((repo / "data" / "raw" / "manifest.yaml").read_text())["logs"]]
    run("--cores", "2", "ingest")
    for i in ids:
        assert (repo / "results" / "logs" / f"{i}.parquet").is_file()
        assert (repo / "results" / "logs" / f"{i}.quality.json").is_file()
        assert (repo / "results" / "figures" / f"{i}_quality.png").is_file()
    assert "Nothing to be done" in run("--cores", "1", "--dry-run", "ingest")
    # rule all asks for the ingest outputs too (they are up to date)
    assert not re.search(r"(?m)^(local)?rule ingest:$", run("--cores", "1", "--dry-run", "all"))
    # a setting passed through params reruns the rule
    cfg = repo / "config" / "config.yaml"
    text, n = re.subn(r"(?m)^(\s*max_gap_s:\s*)1\.0", r"\g<1>2.0", cfg.read_text())
    assert n == 1
    cfg.write_text(text)
    assert re.search(r"(?m)^(local)?rule ingest:$", run("--cores", "1", "--dry-run", "ingest"))
    # a manifest entry whose file is missing: the DAG is refused with the manifest's message
    manifest = yaml.safe_load((repo / "data" / "raw" / "manifest.yaml").read_text())
    manifest["logs"].append(h.entry("tv-missing"))
    (repo / "data" / "raw" / "manifest.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False))
    out = run("--cores", "1", "--dry-run", "ingest", ok=False)
    assert f"logs[{len(ids)}] (id 'tv-missing'): file 'tv-missing.csv' not found" in out
