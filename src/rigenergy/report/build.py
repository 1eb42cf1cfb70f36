"""The report as the workflow builds it: the stage outputs in, the sections in their order, files out.

:func:`write_report` is what rule ``html_report`` calls, :func:`write_tables` what rule
``report_tables`` (and ``rigenergy tables``) calls; both build the same sections, so every table of
the page is a CSV in results/tables. The section order (the DAG's order: data, validation and
estimation, discrepancy, the boomer model, the duty cycle, the other design studies, the speed
optimisation, all runs, stage times, provenance) lives here, not in the rule script.
:func:`discover_inputs` finds the result files in a results directory the way the rules list them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable, Mapping

from rigenergy.io.files import write_text
from rigenergy.report.design import DESIGN_FILES, design_sections
from rigenergy.report.html import assemble, build_report
from rigenergy.report.provenance import embedded_files, git_commit, stage_times
from rigenergy.report.sections import ddp_section, discrepancy_section, figure_key, stage_sections
from rigenergy.report.shift_section import shift_section
from rigenergy.report.tables import TABLES_DIR, write_csvs, write_xlsx


def _first(paths: Iterable[str]) -> str | None:
    paths = list(paths or ())
    return paths[0] if paths else None


def _sections(quality=(), battery=(), torque_converter=(), transmission=(), design=(), discrepancy=(),
              discrepancy_evaluation=(), ddp=(), figures=(), shift=(), estimation_coverage=()) -> tuple[list, list]:
    """The stage sections before and after the duty-cycle breakdown, from the result files."""
    fit = _first(transmission)
    before = stage_sections(quality, battery, fit, fit and str(Path(fit).with_name("timings.json")), torque_converter,
                            coverage=_first(estimation_coverage))
    findings = _first(discrepancy)
    if findings:
        before.append(discrepancy_section(findings, evaluation_file=_first(discrepancy_evaluation)))
    design = [str(p) for p in design]
    design_parts = design_sections(*[next((p for p in design if p.endswith(n)), None) for n in DESIGN_FILES],
                                   figures=figures)
    return before + design_parts[:1], design_parts[1:] + [ddp_section(ddp, figures), shift_section(shift, figures)]


def _runs(summaries) -> dict:
    return {Path(p).stem: json.loads(Path(p).read_text(encoding="utf-8")) for p in summaries}


def write_report(out: str | Path, config: Mapping, *, summaries: Iterable[str], energy_breakdown: str,
                 quality=(), battery=(), torque_converter=(), transmission=(), design=(), discrepancy=(),
                 discrepancy_evaluation=(), ddp=(), shift=(), figures=(), estimation_coverage=(),
                 benchmark_dir: str | Path = "results/benchmarks",
                 config_file=(), vehicle_files=(), repo_dir: str | Path = ".",
                 tables_dir: str | Path | None = TABLES_DIR) -> dict:
    """Build ``out`` (reports/report.html) from the stages' result files.

    Every argument but ``config``, ``benchmark_dir``, ``repo_dir`` and ``tables_dir`` is a list of
    files as the rule lists them (empty where a stage is not configured). ``benchmark_dir`` holds
    Snakemake's benchmark files: the stage times are read from it as found, not as inputs, because
    they change on every run and must not make the report rerun. ``config_file`` and
    ``vehicle_files`` are embedded in the provenance; ``repo_dir`` is the checkout whose git commit
    is printed; ``tables_dir`` is where :func:`write_tables` puts the CSV files (linked from the
    tables; None: no links). Returns counts for the log.
    """
    figures = list(figures)
    runs = _runs(summaries)
    figs = {"energy_breakdown": energy_breakdown, **{figure_key(p): p for p in figures}}
    before, after = _sections(quality, battery, torque_converter, transmission, design, discrepancy,
                              discrepancy_evaluation, ddp, figures, shift, estimation_coverage)
    files = [*([config_file] if isinstance(config_file, (str, Path)) else config_file), *vehicle_files]
    href = Path(os.path.relpath(Path(tables_dir), Path(out).parent)).as_posix() if tables_dir else None
    html = build_report(runs, figs, config, stage_times=stage_times(benchmark_dir), stages_before=before,
                        stages_after=after, provenance={"git": git_commit(repo_dir), "files": embedded_files(files)},
                        tables_href=href)
    write_text(out, html)
    return {"runs": len(runs), "figures": len(figs)}


def write_tables(out_dir: str | Path, duty: Mapping, *, summaries: Iterable[str], quality=(), battery=(),
                 torque_converter=(), transmission=(), design=(), discrepancy=(), discrepancy_evaluation=(), ddp=(),
                 shift=(), figures=(), estimation_coverage=(), xlsx: str | Path | None = None,
                 **_ignored) -> list[Path]:
    """``out_dir/<name>.csv`` for every table of the report (units in the headers), from the same
    result files as :func:`write_report`; ``duty`` is the config's ``duty`` block. With ``xlsx`` and
    openpyxl installed, also one workbook there. Returns the files written."""
    before, after = _sections(quality, battery, torque_converter, transmission, design, discrepancy,
                              discrepancy_evaluation, ddp, figures, shift, estimation_coverage)
    parts = assemble(_runs(summaries), {"duty": dict(duty)}, before, after)
    paths = write_csvs(parts["tables"], out_dir)
    if xlsx:
        book = write_xlsx(parts["tables"], xlsx)
        paths += [book] if book else []
    return paths


def discover_inputs(results: str | Path = "results", config: Mapping | None = None) -> dict:
    """The result files in ``results`` by the keyword arguments of :func:`write_report` and
    :func:`write_tables` (what exists, in the rules' order; the runs in the config's ``simulate``
    order when ``config`` is given)."""
    r = Path(results)

    def glob(pattern):
        return sorted(str(p) for p in r.glob(pattern))

    summaries = glob("simulate/*.json")
    if config and config.get("simulate"):
        order = [f"{x['vehicle']}__{x['cycle']}__{x['mode']}" for x in config["simulate"]]
        summaries.sort(key=lambda p: order.index(Path(p).stem) if Path(p).stem in order else len(order))
    figures = glob("figures/*.png") + [p for d in ("sensitivity", "sizing", "configurations", "gear")
                                       for p in glob(f"{d}/*.png")] + glob("ddp/*/*.png") + glob("shift/*.png")
    return {"summaries": summaries, "energy_breakdown": str(r / "figures" / "energy_breakdown.png"),
            "quality": glob("logs/*.quality.json"), "battery": glob("validation/battery/*.json"),
            "torque_converter": glob("validation/torque_converter/*.json"),
            "transmission": glob("estimation/transmission.json"),
            "estimation_coverage": glob("estimation/coverage.json"),
            "design": [p for n in DESIGN_FILES for p in glob(n)],
            "discrepancy": glob("discrepancy/findings.json"), "discrepancy_evaluation": glob("discrepancy/evaluation.json"),
            "ddp": glob("ddp/*/summary.json"), "shift": glob("shift/*.json"),
            "figures": [p for p in figures if not p.endswith("energy_breakdown.png")]}
