"""What the cold command line loads (issue 17): the one-shot ``rigenergy simulate`` on the boomer
duty must not pay for numba, pandas or jsonschema (valid files go through io.schema_fast). A new
process runs the command and lists the heavy modules it imported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numba", "pandas", "jsonschema", "referencing", "scipy", "matplotlib")
PROBE = """
import json, sys
from rigenergy.cli import main
code = main(sys.argv[1:])
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)), file=sys.stderr)
"""


def test_cold_simulate_loads_none_of_the_heavy_modules(tmp_path):
    cmd = [sys.executable, "-c", PROBE.format(heavy=HEAVY), "simulate", "--vehicle",
           str(ROOT / "config/vehicles/boomer.yaml"), "--cycle", str(ROOT / "config/cycles/boomer_ramp.yaml")]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, check=True)
    loaded = json.loads(out.stderr.strip().splitlines()[-1])
    assert loaded == [], f"the cold simulate command imported {loaded}"
    assert "battery" in out.stdout.lower()  # it did run the simulation


def test_a_bad_vehicle_file_still_gets_jsonschemas_message(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "config/vehicles/boomer.yaml").read_text().replace("mass_kg: 12600", "mass_kg: -1", 1))
    cmd = [sys.executable, "-m", "rigenergy.cli", "simulate", "--vehicle", str(bad), "--cycle",
           str(ROOT / "config/cycles/boomer_ramp.yaml")]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 2
    assert "mass_kg" in out.stderr and "expected a number > 0" in out.stderr
    assert "Traceback" not in out.stderr
