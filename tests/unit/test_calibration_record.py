"""The committed record of the discrepancy calibration (rigenergy.study.discrepancy.calibration_record):
a changed input makes it stale, a fresh one is used without computing, and (slow) a fresh
computation equals the committed record."""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from pathlib import Path

import pytest
import yaml

from rigenergy.study.discrepancy import calibration_record as cr
from rigenergy.study.discrepancy.settings import WORKFLOW_KEYS, validated_block

pytestmark = pytest.mark.unit
ROOT = Path(__file__).resolve().parents[2]

#: a stand-in calibration (synthetic numbers: the tests below never compute one)
FAKE = {"seeds": [1], "largest_gain": 0.5, "seconds": 1.0,
        "settings": {"margin": 1.0, "residual_threshold": {"speed": 2.0}, "excess_floor": {"speed": 0.1}}}


def _block(config=ROOT / "config/config.yaml"):
    block = validated_block(yaml.safe_load(Path(config).read_text(encoding="utf-8")), config)
    return {k: v for k, v in block.items() if k not in WORKFLOW_KEYS}, block["calibration"]


@pytest.fixture()
def inputs(tmp_path):
    """Copies of the calibration's input files (scenario, vehicle, two 'library' files) and a record of them."""
    scen = tmp_path / "scenarios.yaml"
    shutil.copy(ROOT / cr.SCENARIOS, scen)
    veh = tmp_path / "test_vehicle.yaml"
    shutil.copy(ROOT / cr.VEHICLES[0], veh)
    code = [tmp_path / "a.py", tmp_path / "b.py"]
    code[0].write_text("x = 1\n")
    code[1].write_text("y = 2\n")
    settings, cal = _block()
    paths = {"scenarios": scen, "vehicles": [veh], "code": code}
    ins = cr.fingerprint_inputs(settings, cal, **paths)
    record = tmp_path / "record.json"
    record.write_text(json.dumps({"format_version": cr.FORMAT_VERSION, "fingerprint": cr.fingerprint(ins),
                                  "inputs": ins, "calibration": FAKE}))
    return settings, cal, paths, record


def test_file_digest_is_sha256_of_lf_bytes(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_bytes(b"k: 1\nm: 2\n")
    b.write_bytes(b"k: 1\r\nm: 2\r\n")
    from rigenergy.io.sources import file_digest

    assert file_digest(a) == hashlib.sha256(b"k: 1\nm: 2\n").hexdigest() == file_digest(b)


def test_unchanged_inputs_make_a_fresh_record(inputs):
    settings, cal, paths, record = inputs
    st = cr.status(settings, cal, record, **paths)
    assert st["fresh"] and st["changed"] == []


@pytest.mark.parametrize("what", ["scenario", "vehicle", "code", "seeds", "settings"])
def test_a_changed_input_makes_the_record_stale(inputs, what):
    settings, cal, paths, record = inputs
    if what == "scenario":
        paths["scenarios"].write_text(paths["scenarios"].read_text() + "\n# edited\n")
    elif what == "vehicle":
        paths["vehicles"][0].write_text(paths["vehicles"][0].read_text().replace("mass_kg:", "mass_kg:  ", 1))
    elif what == "code":
        paths["code"][1].write_text("y = 3\n")
    elif what == "seeds":
        cal = {**cal, "seeds": [*cal["seeds"], 9999]}
    else:
        settings = {**settings, "margin": settings["margin"] * 2}
    st = cr.status(settings, cal, record, **paths)
    assert not st["fresh"]
    named = {"scenario": "scenarios.yaml", "vehicle": "test_vehicle.yaml", "code": "b.py",
             "seeds": "config block discrepancy", "settings": "config block discrepancy"}[what]
    assert any(named in c for c in st["changed"]), st["changed"]
    assert len(st["changed"]) == 1, st["changed"]


def test_missing_or_foreign_record_is_stale(inputs, tmp_path):
    settings, cal, paths, _ = inputs
    assert cr.status(settings, cal, tmp_path / "none.json", **paths)["changed"] == ["no record"]
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"margin": 1}))
    assert not cr.status(settings, cal, other, **paths)["fresh"]


def test_stage_uses_a_fresh_record_without_computing(inputs, tmp_path, monkeypatch):
    settings, cal, paths, record = inputs
    monkeypatch.setattr(cr, "fingerprint_inputs", _with_code(cr.fingerprint_inputs, paths["code"]))
    monkeypatch.setattr(cr, "compute", lambda *a, **k: pytest.fail("computed although the record is fresh"))
    out = tmp_path / "calibration.json"
    c = cr.calibration_stage(settings, cal, out, record, scenarios=paths["scenarios"], vehicles=paths["vehicles"])
    written = json.loads(out.read_text())
    assert written == c
    assert written["settings"] == FAKE["settings"] and written["largest_gain"] == 0.5
    assert written["source"]["kind"] == "committed record"


def test_stage_computes_when_stale_and_says_how_to_refresh(inputs, tmp_path, monkeypatch, caplog):
    settings, cal, paths, record = inputs
    paths["code"][0].write_text("x = 2\n")
    monkeypatch.setattr(cr, "fingerprint_inputs", _with_code(cr.fingerprint_inputs, paths["code"]))
    calls = []
    monkeypatch.setattr(cr, "compute", lambda *a, **k: calls.append(a) or {**FAKE, "largest_gain": 0.25})
    out = tmp_path / "calibration.json"
    with caplog.at_level(logging.WARNING):
        cr.calibration_stage(settings, cal, out, record, scenarios=paths["scenarios"], vehicles=paths["vehicles"])
    assert len(calls) == 1
    written = json.loads(out.read_text())
    assert written["largest_gain"] == 0.25 and written["source"]["kind"] == "computed"
    assert any("a.py" in c for c in written["source"]["changed"])
    assert "stale" in caplog.text and "rigenergy calibrate --write" in caplog.text


def _with_code(fn, files):
    """fingerprint_inputs with the test's stand-in library files (the stage fingerprints the real ones)."""
    def wrapped(settings, calibration, scenarios=cr.SCENARIOS, vehicles=cr.VEHICLES, code=None):
        return fn(settings, calibration, scenarios, vehicles, files)
    return wrapped


@pytest.mark.slow
def test_committed_record_is_fresh_and_equals_a_fresh_computation(monkeypatch):
    """The committed record matches main's inputs, and computing the calibration now gives its numbers
    (about a minute of CPU; refresh a stale record with `rigenergy calibrate --write`)."""
    monkeypatch.chdir(ROOT)
    settings, cal = _block()
    st = cr.status(settings, cal, cr.RECORD)
    assert st["fresh"], f"{cr.RECORD} is stale (changed: {st['changed']}); refresh: {cr.REFRESH}"
    # the seeds in two processes: independent cases, so the numbers do not depend on the process count
    # (`make calibration` writes the record with 2, `rigenergy calibrate --write` with 1)
    fresh = cr.compute(settings, cal, workers=2)
    committed = st["record"]["calibration"]
    drop = ("seconds",)
    assert {k: v for k, v in fresh.items() if k not in drop} == {k: v for k, v in committed.items() if k not in drop}
