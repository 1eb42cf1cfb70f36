"""The Snakemake workflow, run for real in a temporary copy of the repository.

1. ``snakemake --cores 2 report`` builds reports/report.html with the figure embedded and the
   duty cycle's battery energy as the JSON summaries hold it.
2. Reruns are right: after editing the boomer's rolling resistance a dry run schedules the
   simulation job (every run of config `simulate`), the figure and the report, and none of the
   test vehicle's stages; after editing the
   report title only the report reruns (a config value passed through ``params:``).
3. Rebuilding everything gives byte-identical results, figure and report.
"""

from __future__ import annotations

import base64
import json
import re
import shutil
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

def duty_runs(repo: Path) -> dict[str, Path]:
    config = yaml.safe_load((repo / "config" / "config.yaml").read_text())
    d = config["duty"]
    return {m: repo / "results" / "simulate" / f"{d['vehicle']}__{d['cycle']}__{m}.json" for m in ("qss", "dynamic")}


@pytest.fixture(scope="module")
def built(shipped_build) -> Path:
    """A copy of the repository (with the shipped logs and profiles) in which ``snakemake --cores 2
    report`` has run: the session's ``shipped_build``, which the tests here only read; the tests
    that edit or rebuild work on a copy of it (:func:`rebuilt_copy`)."""
    return shipped_build


def rebuilt_copy(built: Path, dest: Path) -> Path:
    """A copy of the built repository, results and Snakemake's metadata included."""
    shutil.copytree(built, dest, symlinks=True, ignore=shutil.ignore_patterns("__pycache__", "locks"))
    return dest


# ----------------------------------------------------------------------------- 1. the report

def test_report_embeds_figure_and_duty_numbers(built):
    html_path = built / "reports" / "report.html"
    assert html_path.is_file()
    html = html_path.read_text(encoding="utf-8")

    # the figure is embedded, byte for byte, and nothing is fetched over the network
    embedded = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert embedded, "no embedded PNG in the report"
    png = (built / "results" / "figures" / "energy_breakdown.png").read_bytes()
    assert png.startswith(b"\x89PNG")
    assert png in {base64.b64decode(e) for e in embedded}
    assert not re.search(r'(?:src|href)="(?:https?:)?//', html), "the report references a network resource"

    # the key numbers of the duty cycle are the ones in the JSON summaries
    for mode, path in duty_runs(built).items():
        summary = json.loads(path.read_text())
        assert summary["mode"] == mode
        energy = summary["battery_energy_kWh"]
        assert energy > 0
        assert f"{energy:.3f}\u00a0kWh" in html, f"{mode} battery energy {energy:.3f} kWh not in the ledger table"
        duty = html.split('<section id="duty">', 1)[1]
        assert f"{energy:.2f}" in duty.split('class="lead"', 1)[1].split("</p>", 1)[0], \
            f"{mode} battery energy {energy:.2f} not in the leading sentence"
        km = summary["distance_m"] / 1000.0
        assert f"{energy / km:.2f}" in html
        assert f"{summary['soc_end_pct']:.1f}" in html

    # header: the config digest and the section the brief asks for
    assert re.search(r"<code class=\"digest\">[0-9a-f]{64}</code>", html)
    assert "Boomer duty cycle: energy breakdown" in html
    assert "no energy number" in html  # the thesis gives the cycle, not its energy


# ----------------------------------------------------------------------------- 2. reruns

def test_vehicle_edit_reruns_only_that_vehicle(built, tmp_path, wf):
    repo = rebuilt_copy(built, tmp_path / "repo")
    assert wf.dry_run_jobs(repo, "report") == [], "an untouched copy should be up to date"

    vehicle = repo / "config" / "vehicles" / "boomer.yaml"
    text, n = re.subn(r"(?m)^rolling_resistance:\s*0\.03\b", "rolling_resistance: 0.035", vehicle.read_text())
    assert n == 1, "boomer.yaml no longer has 'rolling_resistance: 0.03'; update the test"
    vehicle.write_text(text)

    jobs = wf.dry_run_jobs(repo, "report")
    rules = {rule for rule, _ in jobs}
    assert {"simulate", "energy_breakdown", "html_report"} <= rules
    config = yaml.safe_load((repo / "config" / "config.yaml").read_text())
    # every run of config `simulate` is one job (one import for all), so that job reruns whole
    expected = {f"results/simulate/{r['vehicle']}__{r['cycle']}__{r['mode']}.json" for r in config["simulate"]}
    simulated = {o for rule, outs in jobs if rule == "simulate" for o in outs if o.endswith(".json")}
    assert simulated == expected
    # nothing else that reads only the test vehicle (its logs, validation, estimation, discrepancy)
    assert not rules & {"ingest", "validate_battery", "estimate_transmission", "discrepancy",
                        "discrepancy_calibration"}, rules


def test_params_edit_reruns_only_the_report(built, tmp_path, wf):
    repo = rebuilt_copy(built, tmp_path / "repo")
    cfg = repo / "config" / "config.yaml"
    text, n = re.subn(r'(?m)^(\s*title:\s*")', r"\1Edited: ", cfg.read_text())
    assert n == 1
    cfg.write_text(text)
    jobs = wf.dry_run_jobs(repo, "report")
    assert {rule for rule, _ in jobs} == {"html_report", "report"}


# ----------------------------------------------------------------------------- 3. byte-stable

def test_rebuild_is_byte_identical(built, tmp_path, wf):
    built = rebuilt_copy(built, tmp_path / "repo")  # the copy keeps the files' modification times
    files = [built / "reports" / "report.html",
             *sorted(p for p in (built / "results").rglob("*") if p.is_file() and p.suffix in (".json", ".png", ".csv", ".parquet")
                     and "benchmarks" not in p.parts and p.name != "timings.json")]
    assert len(files) > 20
    before = {f: (wf.comparable(f), f.stat().st_mtime_ns) for f in files}
    wf.run_snakemake(built, "--cores", "2", "--forceall", "report")
    for f in files:
        data, mtime = before[f]
        assert f.stat().st_mtime_ns != mtime, f"{f.name} was not rebuilt"
        assert wf.comparable(f) == data, f"{f.relative_to(built)} differs after a rebuild"


def test_exploration_notebook_runs_top_to_bottom(built):
    """reports/explore.ipynb runs against the built results (nbclient), so it cannot rot."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "reports" / "explore.ipynb", as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(built)}}).execute()
    outputs = "".join(o.get("text", "") + str(o.get("data", {}).get("text/plain", ""))
                      for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "results/ exists: True" in outputs
    assert "boomer__boomer_ramp__qss" in outputs  # the summaries table has the duty runs
    assert not any(o.get("output_type") == "error" for c in nb.cells for o in c.get("outputs", []))
    plots = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(plots) >= 3, f"the notebook shows {len(plots)} plots inline (expected at least 3)"
    assert "each extra tonne costs" in outputs  # the worked what-if reran the QSS
