"""The committed record of the discrepancy calibration, used while its inputs are unchanged.

The calibration (:func:`rigenergy.study.discrepancy.evaluation.calibrate`: effect-free rig logs of
12 seeds, about a minute of CPU) depends only on its inputs: the config's ``discrepancy`` block
(search settings and ``calibration`` seeds and factors, defaults filled from the schema), the rig
scenario file, the vehicle file the rig drives, and the source of the library modules it runs.
Their fingerprint is a sha256 over canonical bytes: the block as sorted JSON and every file's
sha256 (LF line endings) under its path (library files relative to the package's parent,
``rigenergy/...``). ``data/calibration/discrepancy_calibration.json`` holds the calibration with the
fingerprint and the per-input digests it was computed from. Rule ``discrepancy_calibration``
(:func:`calibration_stage`) copies it when the fingerprints match, else computes the calibration
as before and logs which inputs changed and how to refresh the record (``rigenergy calibrate
--write``, ``make calibration``). Python and library versions are recorded, not fingerprinted
(the written numbers are rounded to 10 digits: :mod:`rigenergy.study.discrepancy.record`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from rigenergy.io.files import write_json
from rigenergy.io.sources import PACKAGE, file_digest, library_files

log = logging.getLogger(__name__)

#: The committed record (relative to the repository).
RECORD = "data/calibration/discrepancy_calibration.json"
#: The rig scenario file, the vehicle files the calibration's rig drives and their directory.
SCENARIOS = "config/rig/scenarios.yaml"
VEHICLES = ("config/vehicles/test_vehicle.yaml",)
VEHICLES_DIR = "config/vehicles"
#: The library modules the calibration runs (their imports are followed: rigenergy.io.sources).
CODE = ("study.discrepancy.evaluation",)
#: How to refresh a stale record.
REFRESH = "`rigenergy calibrate --write` (or `make calibration`), then commit " + RECORD
FORMAT_VERSION = 1


def code_files() -> list[Path]:
    """The library source files the calibration runs (those of the imported package)."""
    return library_files(*CODE, root=PACKAGE)


def fingerprint_inputs(settings: Mapping, calibration: Mapping, scenarios: str | Path = SCENARIOS,
                       vehicles: Sequence[str | Path] = VEHICLES, code: Sequence[str | Path] | None = None) -> dict:
    """The calibration's inputs as canonical data: the config block and {path: sha256} of every file."""
    files = {Path(p).as_posix(): file_digest(p) for p in [scenarios, *vehicles]}
    for p in (code_files() if code is None else code):
        p = Path(p)
        try:
            name = p.resolve().relative_to(PACKAGE.parent).as_posix()
        except ValueError:
            name = p.as_posix()
        files[name] = file_digest(p)
    block = json.loads(json.dumps({"settings": dict(settings), "calibration": dict(calibration)}, sort_keys=True))
    return {"config": block, "files": dict(sorted(files.items()))}


def fingerprint(inputs: Mapping) -> str:
    """sha256 of the inputs' canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def read_record(path: str | Path = RECORD) -> dict | None:
    """The committed record, or None when the file is missing or not a record of this format."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except ValueError:
        return None
    ok = isinstance(rec, dict) and rec.get("format_version") == FORMAT_VERSION and "calibration" in rec
    return rec if ok else None


def changed_inputs(record: Mapping | None, inputs: Mapping) -> list[str]:
    """What differs between the record's inputs and ``inputs`` (['no record'] without one)."""
    if record is None:
        return ["no record"]
    old = record.get("inputs", {})
    out = ["config block discrepancy"] if old.get("config") != inputs["config"] else []
    before, now = old.get("files", {}), inputs["files"]
    out += [f"{name} ({'new' if name not in before else 'gone' if name not in now else 'edited'})"
            for name in sorted(set(before) | set(now)) if before.get(name) != now.get(name)]
    return out


def status(settings: Mapping, calibration: Mapping, record_path: str | Path = RECORD, **paths) -> dict:
    """{'fresh': bool, 'fingerprint', 'record_fingerprint', 'changed': [...], 'inputs'} of the record."""
    inputs = fingerprint_inputs(settings, calibration, **paths)
    rec = read_record(record_path)
    fp = fingerprint(inputs)
    fresh = rec is not None and rec.get("fingerprint") == fp
    return {"fresh": fresh, "fingerprint": fp, "record_fingerprint": rec.get("fingerprint") if rec else None,
            "changed": [] if fresh else changed_inputs(rec, inputs), "inputs": inputs, "record": rec}


def compute(settings: Mapping, calibration: Mapping, scenarios: str | Path = SCENARIOS,
            vehicles_dir: str | Path = VEHICLES_DIR, workers: int = 1) -> dict:
    """The calibration computed now (as rule discrepancy_calibration always did), rounded as written."""
    from rigenergy.study.discrepancy.evaluation import calibrate
    from rigenergy.study.discrepancy.record import rounded
    from rigenergy.study.discrepancy.settings import Settings

    c = calibrate(Settings.from_mapping(settings), seeds=calibration["seeds"], base_path=scenarios,
                  vehicles_dir=vehicles_dir, workers=workers, margin_factor=calibration["margin_factor"],
                  threshold_factor=calibration["threshold_factor"])
    c["seconds"] = round(c["seconds"], 1)
    return rounded(c)


def write_record(settings: Mapping, calibration: Mapping, record_path: str | Path = RECORD,
                 scenarios: str | Path = SCENARIOS, vehicles: Sequence[str | Path] = VEHICLES,
                 vehicles_dir: str | Path = VEHICLES_DIR, workers: int = 1) -> dict:
    """Compute the calibration and write the committed record with its fingerprint (``rigenergy
    calibrate --write``)."""
    import platform

    import numpy

    inputs = fingerprint_inputs(settings, calibration, scenarios, vehicles)
    rec = {"format_version": FORMAT_VERSION, "fingerprint": fingerprint(inputs),
           "about": "rigenergy.study.discrepancy.calibration_record; refresh: " + REFRESH,
           "computed_with": {"python": platform.python_version(), "numpy": numpy.__version__},
           "inputs": inputs, "calibration": compute(settings, calibration, scenarios, vehicles_dir, workers)}
    write_json(record_path, rec)
    return rec


def calibration_stage(settings: Mapping, calibration: Mapping, out_path: str | Path, record_path: str | Path = RECORD,
                      scenarios: str | Path = SCENARIOS, vehicles: Sequence[str | Path] = VEHICLES,
                      vehicles_dir: str | Path = VEHICLES_DIR, workers: int = 1) -> dict:
    """Rule discrepancy_calibration: the committed record's calibration when its fingerprint
    matches the inputs, else the calibration computed now (the log names the changed inputs and
    how to refresh the record). Writes results/discrepancy/calibration.json (with ``source``)."""
    t0 = time.process_time()
    st = status(settings, calibration, record_path, scenarios=scenarios, vehicles=vehicles)
    if st["fresh"]:
        c = dict(st["record"]["calibration"])
        c["source"] = {"kind": "committed record", "path": str(record_path), "fingerprint": st["fingerprint"]}
        log.info("calibration from the committed record %s (fingerprint %s, inputs unchanged; %.2f s CPU)",
                 record_path, st["fingerprint"][:12], time.process_time() - t0)
    else:
        log.warning("the committed calibration record %s is stale (changed: %s); computing the calibration "
                    "here. Refresh the record: %s", record_path, ", ".join(st["changed"]), REFRESH)
        c = compute(settings, calibration, scenarios, vehicles_dir, workers)
        c["source"] = {"kind": "computed", "fingerprint": st["fingerprint"], "stale_record": str(record_path),
                       "changed": st["changed"]}
    write_json(out_path, c)
    return c
