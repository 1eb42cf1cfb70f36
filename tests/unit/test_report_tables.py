"""The report's number helper, its tables (HTML cells and CSV files), the page's layers, the
stage registry of ``rigenergy run``, the command line's new options and the progress bars."""

from __future__ import annotations

import ast
import csv
import io
import json
import re
from pathlib import Path

import pytest

from rigenergy import cli, progress
from rigenergy.report.numbers import MINUS, NBSP, num, plus_minus
from rigenergy.report.provenance import git_commit, stage_totals
from rigenergy.report.tables import Cell, Column, cell_html, csv_text, table, write_csvs
from rigenergy.stages import STAGES, snakemake_command, stage

ROOT = Path(__file__).resolve().parents[2]


# ----------------------------------------------------------------------------- numbers by quantity
def test_num_formats_by_quantity():
    assert num(7, "count") == "7"
    assert num(26882, "count") == f"26{NBSP}882"
    assert num(29.58345, "energy_kWh") == f"29.6{NBSP}kWh"  # 3 significant figures
    assert num(0.9996, "energy_kWh") == f"1.00{NBSP}kWh"  # rounding carries into the next decade
    assert num(12345.6, "energy_kWh") == f"12{NBSP}300{NBSP}kWh"
    assert num(29.58345, "ledger_kWh") == f"29.583{NBSP}kWh"  # the ledger keeps 1 Wh everywhere
    assert num(0.951, "share") == f"95.1{NBSP}%"
    assert num(6000.0, "value") == f"6{NBSP}000"  # a parameter as written: no "6 000.0000"
    assert num(1.0, "value") == "1"
    assert num(-3.55e-15, "residual_kWh") == f"{MINUS}3.55e{MINUS}15{NBSP}kWh"
    assert num(2.4e-4, "index") == "0.00024"  # a tiny sensitivity is not printed as 0.00
    assert num(None, "energy_kWh") == num(float("nan"), "count") == "–"
    assert num("given", "count") == "given"


def test_plus_minus_gives_the_value_to_the_error_s_decimal_place():
    assert plus_minus(1.365748, 0.002553, "kg m²") == f"1.3657 ± 0.0026{NBSP}kg m²"
    assert plus_minus(11.304, 0.0857, "N m") == f"11.304 ± 0.086{NBSP}N m"


# ----------------------------------------------------------------------------- tables
def _table():
    cols = [Column("Log", code=True), Column("Energy", "energy_kWh"), Column("Share", "share"),
            Column("Wall time", "time_s", timing=True), Column("Mixed", "cell")]
    return table("demo", "A demo", cols, [["a<b", 29.58345, 0.5, 1.25, Cell(0.25, "share")],
                                           ["c", None, None, None, Cell(None, "count")]])


def test_table_cells_in_html_and_csv():
    tb = _table()
    cols = tb["columns"]
    assert str(cell_html("a<b", cols[0])) == "<code>a&lt;b</code>"  # escaped once, not twice
    assert str(cell_html(29.58345, cols[1])) == f"29.6{NBSP}kWh"
    assert str(cell_html(1.25, cols[3])) == f'<span class="timing">1.25{NBSP}s</span>'
    assert str(cell_html(Cell(0.25, "share"), cols[4])) == f"25.0{NBSP}%"
    rows = list(csv.reader(io.StringIO(csv_text(tb))))
    assert rows[0] == ["Log", "Energy [kWh]", "Share [%]", "Mixed"]  # units in the headers, no wall time
    assert rows[1] == ["a<b", repr(29.58345), "50.0", "25.0"]  # raw values, shares in percent
    assert rows[2] == ["c", "", "", ""]


def test_table_rejects_ragged_rows_and_repeated_names(tmp_path):
    with pytest.raises(ValueError, match="cells"):
        table("x", "x", [Column("a")], [[1, 2]])
    with pytest.raises(ValueError, match="two report tables"):
        write_csvs([_table(), _table()], tmp_path)
    assert [p.name for p in write_csvs([_table(), {**_table(), "name": "other", "export": False}], tmp_path)] == \
        ["demo.csv"]


# ----------------------------------------------------------------------------- the page and its tables
@pytest.fixture(scope="module")
def duty_runs(tmp_path_factory, vehicles_dir, cycles_dir):
    from rigenergy.simulation.figures import write_energy_breakdown
    from rigenergy.simulation.run import simulate_stage

    out = tmp_path_factory.mktemp("duty")
    files = []
    for mode in ("qss", "dynamic"):
        stem = out / f"test_vehicle__slope_route__{mode}"
        simulate_stage(vehicles_dir / "test_vehicle.yaml", cycles_dir / "slope_route.yaml", mode,
                       stem.with_suffix(".json"), stem.with_suffix(".parquet"))
        files.append(str(stem.with_suffix(".json")))
    write_energy_breakdown({"qss": files[0], "dynamic": files[1]}, out / "energy_breakdown.png")
    return out, files


def test_write_tables_gives_the_duty_ledger_and_the_runs(duty_runs, tmp_path):
    from rigenergy.report.build import write_tables

    _, files = duty_runs
    paths = write_tables(tmp_path / "tables", {"vehicle": "test_vehicle", "cycle": "slope_route"}, summaries=files)
    assert {p.name for p in paths} == {"duty_energy_ledger.csv", "duty_other_quantities.csv", "simulation_runs.csv"}
    with (tmp_path / "tables" / "duty_energy_ledger.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    qss = json.loads(Path(files[0]).read_text())
    terms = [r for r in rows if r["Group"] != "total"]
    total = sum(float(r["quasi-static (qss) energy [kWh]"]) for r in terms)
    assert total == pytest.approx(qss["ledger"]["rhs_kWh"], abs=1e-9)


def test_report_page_in_layers(duty_runs, tmp_path, vehicles_dir):
    from rigenergy.report.build import write_report

    out, files = duty_runs
    config = {"duty": {"vehicle": "test_vehicle", "cycle": "slope_route"}, "report": {"title": "T"}}
    (tmp_path / "config.yaml").write_text("duty: {}\n")
    write_report(tmp_path / "reports" / "report.html", config, summaries=files,
                 energy_breakdown=str(out / "energy_breakdown.png"), benchmark_dir=tmp_path / "none",
                 config_file=str(tmp_path / "config.yaml"), vehicle_files=[str(vehicles_dir / "test_vehicle.yaml")],
                 repo_dir=tmp_path, tables_dir=tmp_path / "results" / "tables")
    html = (tmp_path / "reports" / "report.html").read_text(encoding="utf-8")
    assert html.index('id="answers"') < html.index('<section id="duty">')
    assert re.search(r'<li>Duty cycle \(test_vehicle on slope_route\).*?<a href="#duty">', html)
    assert re.search(r'<section id="duty">\s*<details open', html)
    assert re.search(r'<section id="provenance">\s*<details>', html)  # collapsed by default
    assert "not a git checkout" in html and "test_vehicle.yaml" in html and "mass_kg" in html
    assert 'href="../results/tables/simulation_runs.csv"' in html
    assert "&amp;lt;" not in html


def test_git_commit_and_stage_totals(tmp_path):
    assert git_commit(tmp_path) == "not a git checkout"
    assert re.match(r"[0-9a-f]{40}", git_commit(ROOT)) or git_commit(ROOT) == "not a git checkout"
    rows = stage_totals({"ddp/boomer": 2.0, "ddp/test": 3.0, "validate_battery_tv-01": 1.0, "design/sensitivity": 4.0})
    assert rows[0] == {"rule": "ddp", "jobs": 2, "total_s": 5.0, "longest_s": 3.0}
    assert [r["rule"] for r in rows] == ["ddp", "sensitivity", "validate_battery"]  # by name, not by time


# ----------------------------------------------------------------------------- rigenergy run STAGE
def _rule_scripts() -> dict[str, str]:
    """rule name -> script file name, from workflow/rules/*.smk."""
    out = {}
    for smk in sorted((ROOT / "workflow" / "rules").glob("*.smk")):
        rule = None
        for line in smk.read_text(encoding="utf-8").splitlines():
            m = re.match(r"^\s*rule (\w+):", line)
            if m:
                rule = m.group(1)
            m = re.match(r"^\s*use rule (\w+) as (\w+) with:", line)  # a derived rule runs its parent's script
            if m and m.group(1) in out:
                out[m.group(2)] = out[m.group(1)]
                rule = None
            m = re.search(r'"\.\./scripts/(\w+\.py)"', line)
            if m and rule:
                out[rule] = m.group(1)
    return out


def test_every_rule_with_a_script_is_a_stage_calling_what_its_script_imports():
    scripts = _rule_scripts()
    by_rule = {s.rule: s for s in STAGES}
    assert set(scripts) == set(by_rule), "rules with a script and the stages of rigenergy.stages differ"
    for rule, script in scripts.items():
        tree = ast.parse((ROOT / "workflow" / "scripts" / script).read_text(encoding="utf-8"))
        imported = {f"{n.module}:{a.name}" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
        assert by_rule[rule].function in imported, f"{script} does not import {by_rule[rule].function}"
        module, func = by_rule[rule].function.split(":")
        assert callable(getattr(__import__(module, fromlist=[func]), func))


def test_snakemake_command_of_a_stage():
    cmd = snakemake_command(stage("sensitivity"), 3, force=True, extra=("--quiet", "reason"))
    assert cmd[1:] == ["--cores", "3", "--until", "sensitivity", "--forcerun", "sensitivity", "--quiet", "reason", "all"]
    assert snakemake_command(stage("discrepancy-evaluation"))[-1] == "results/discrepancy/evaluation.json"
    with pytest.raises(Exception, match="unknown stage 'nope'"):
        stage("nope")


def test_cli_version_and_run_help_for_every_stage(capsys):
    with pytest.raises(SystemExit) as e:
        cli.build_parser().parse_args(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("rigenergy ")
    with pytest.raises(SystemExit) as e:  # the list of every stage (help texts with '%' in them)
        cli.main(["run", "--help"])
    listed = capsys.readouterr().out
    assert e.value.code == 0 and all(s.name in listed for s in STAGES)
    for s in STAGES:
        with pytest.raises(SystemExit) as e:
            cli.build_parser().parse_args(["run", s.name, "--help"])
        assert e.value.code == 0
        assert f"Rule {s.rule}; its script calls {s.function}" in " ".join(capsys.readouterr().out.split())


def test_simulate_format_table(capsys, vehicles_dir, cycles_dir):
    rc = cli.main(["simulate", "--vehicle", str(vehicles_dir / "test_vehicle.yaml"), "--cycle",
                   str(cycles_dir / "slope_route.yaml"), "--format", "table"])
    out = capsys.readouterr().out
    assert rc == 0
    line = next(ln for ln in out.splitlines() if ln.startswith("battery_energy_kWh "))
    assert re.search(r"\s\d+\.\d+$", line)
    assert "ledger.residual_kWh" in out


def test_tables_command_from_a_results_tree(duty_runs, tmp_path, capsys):
    out, files = duty_runs
    results = tmp_path / "results" / "simulate"
    results.mkdir(parents=True)
    for f in files:
        (results / Path(f).name).write_text(Path(f).read_text())
    cfg = tmp_path / "config.yaml"
    cfg.write_text("duty: {vehicle: test_vehicle, cycle: slope_route}\n")
    rc = cli.main(["tables", "--out", str(tmp_path / "t"), "--results", str(tmp_path / "results"), "--config", str(cfg)])
    assert rc == 0
    assert (tmp_path / "t" / "simulation_runs.csv").is_file()


# ----------------------------------------------------------------------------- progress bars
def test_progress_is_silent_without_a_terminal_and_shows_when_forced(monkeypatch, capsys):
    monkeypatch.delenv("RIGENERGY_PROGRESS", raising=False)
    assert list(progress.progress(range(3), desc="x")) == [0, 1, 2]
    with progress.progress(total=2, desc="y") as bar:
        bar.update()
    assert capsys.readouterr().err == ""  # pytest's stderr is not a terminal
    monkeypatch.setenv("RIGENERGY_PROGRESS", "1")
    assert list(progress.progress(range(3), desc="forced", delay_s=0)) == [0, 1, 2]
    assert "forced" in capsys.readouterr().err


def test_discrepancy_evaluation_table_has_a_column_pair_per_rig(tmp_path):
    """The evaluation table shows every source of logs apart; a criterion that does not apply to a
    rig is empty there (synthetic evaluation record, numbers made up for the test)."""
    from rigenergy.report.sections import _evaluation_table

    own = {"single_named_right_pct": 100.0, "magnitude_within_20pct_pct": 100.0, "magnitude_error_median": 0.005,
           "gap_shrink_at_least_50_pct": 100.0, "effect_free_clean_pct": 100.0, "pair_both_named_pct": 100.0,
           "left_out_no_confident_wrong_pct": 100.0, "left_out_unexplained_pct": 75.0,
           "counts": {"single": 26, "pair": 12, "effect_free": 8, "left_out": 8}}
    variant = {**own, "single_named_right_pct": 88.9, "counts": {"single": 18, "pair": 4, "effect_free": 6,
                                                                "left_out": 4}}
    # (the rigs in the order a JSON file with sorted keys has them: the table puts them own, variant, PyBaMM)
    ev = {"targets": own, "rigs": {"own": {"targets": own},
                                   "pybamm": {"targets": {"no_wrong_confident_name_pct": 50.0,
                                                          "counts": {"pybamm": 2}}},
                                   "variant": {"targets": variant}}}
    path = tmp_path / "evaluation.json"
    path.write_text(json.dumps(ev))
    t = _evaluation_table(json.loads(path.read_text()))
    labels = [c.label for c in t["columns"]]
    assert labels[:2] == ["Criterion", "Target"] and len(labels) == 2 + 2 * 3
    rows = {r[0]: r for r in t["rows"]}
    single = rows["single effect: right name first"]
    assert single[1] == f"≥{NBSP}95{NBSP}%" and single[2:6] == [1.0, 26, 0.889, 18] and single[6:] == [None, None]
    assert rows["pair: both effects named"][2:6] == [1.0, 12, 1.0, 4]
    assert rows["outside the vocabulary: unexplained_residual"][2] == 0.75
    pyb = rows["PyBaMM cells: no wrong confident name"]
    assert pyb[2:6] == [None, None, None, None] and pyb[6:] == [0.5, 2]
    # an evaluation file from before the per-rig scoring: the own rig only
    path.write_text(json.dumps({"targets": own}))
    assert len(_evaluation_table(json.loads(path.read_text()))["columns"]) == 4
    # the sentence says per rig what is met and names what is missed, with the figure and the target
    from rigenergy.report.sections import _evaluation_sentence

    path.write_text(json.dumps(ev))
    said = _evaluation_sentence(json.loads(path.read_text()))
    assert "Project's rig: 6 of 7 criteria met; missed: outside the vocabulary" in said
    assert "Variant rig: 5 of 7 criteria met; missed: single effect: right name first 88.9" in said
    assert "(target 95 %)" in said and "PyBaMM cells: 0 of 1 criteria met" in said


def test_estimation_coverage_sentence_and_table(tmp_path):
    """The coverage record (synthetic numbers) becomes one sentence and a table row per rig and parameter."""
    from rigenergy.report.sections import _coverage_table

    par = lambda covered: {"cases": 10, "covered": covered, "coverage_pct": 10.0 * covered, "mean_abs_error": 0.02,
                           "within_10_pct": covered - 1, "within_25_pct": covered, "mean_half_width": 0.05}
    rec = {"model_error": "max_lof_cluster", "goal_coverage_pct": 90, "seeds": 10,
           "rigs": {"own": {"coverage_pct": 100.0, "parameters": {"inertia_kgm2": par(10)}},
                    "variant": {"coverage_pct": 80.0, "parameters": {"inertia_kgm2": par(8)}}}}
    path = tmp_path / "coverage.json"
    path.write_text(json.dumps(rec))
    sentence, t = _coverage_table(path)
    assert f"project's rig 100.0{NBSP}% of 10 intervals; variant rig 80.0{NBSP}% of 10 intervals (goal 90 %)" in sentence
    assert "the wider of the lack-of-fit inflation" in sentence
    assert [r[:5] for r in t["rows"]] == [["project's rig", "J", 10, 10, 1.0], ["variant rig", "J", 8, 10, 0.8]]
    assert [r[6:8] for r in t["rows"]] == [[9, 10], [7, 8]]  # the recovery counts (within 10 % / 25 %)
    assert _coverage_table(tmp_path / "missing.json") is None
