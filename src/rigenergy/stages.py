"""Every workflow stage by name: its rule, the library function its rule script calls, how to run it.

``rigenergy run STAGE`` brings the stage's outputs up to date through the workflow itself
(``snakemake --cores N --until RULE TARGET``): the rule's script calls :attr:`Stage.function` with
the inputs, parameters and outputs the rules compute from ``config/config.yaml``, upstream stages
run first when their outputs are missing or stale, and a result is the same file whichever way it
was made. ``tests/unit/test_stages.py`` checks that this table and ``workflow/`` agree (every rule
with a script has a stage, and each stage's function is the one its script imports).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from rigenergy.errors import RigenergyError


@dataclass(frozen=True)
class Stage:
    """A workflow stage: the command-line name, the Snakemake rule, the library function its rule
    script calls (``module:function``), what it does, and the target that contains its outputs."""

    name: str
    rule: str
    function: str
    summary: str
    target: str = "all"
    docs: str = ""


STAGES: tuple[Stage, ...] = (
    Stage("ingest", "ingest", "rigenergy.study.ingest.stage:ingest_stage",
          "check the raw logs of data/raw and clean them onto a uniform grid (results/logs/)", docs="docs/ingest.md"),
    Stage("validate-battery", "validate_battery", "rigenergy.study.validation.stage:battery_stages",
          "battery model against the measured voltage and SOC, every log in one job (results/validation/battery/)",
          docs="docs/validation.md"),
    Stage("estimate-transmission", "estimate_transmission", "rigenergy.study.estimation.stage:estimation_stage",
          "transmission inertia and friction by GA, SLSQP and hybrid (results/estimation/)", docs="docs/validation.md"),
    Stage("estimation-coverage", "estimation_coverage", "rigenergy.study.estimation.evaluation:coverage",
          "coverage of the estimate's 95 % intervals on rig logs of known, drawn truth (own and variant rig; "
          "about 4 min)", target="results/estimation/coverage.json", docs="docs/validation.md"),
    Stage("validate-torque-converter", "validate_torque_converter",
          "rigenergy.study.validation.stage:torque_converter_stage",
          "torque-converter model against the measured pump and turbine speeds (results/validation/torque_converter/)",
          docs="docs/validation.md"),
    Stage("discrepancy-calibration", "discrepancy_calibration",
          "rigenergy.study.discrepancy.calibration_record:calibration_stage",
          "margins and thresholds of the discrepancy search from effect-free rig logs (the committed record "
          "data/calibration/ while its inputs are unchanged)", docs="docs/discrepancy.md"),
    Stage("discrepancy", "discrepancy", "rigenergy.study.discrepancy.stage:run_tables",
          "name the effects the model misses in the logs; the model patch (results/discrepancy/)",
          docs="docs/discrepancy.md"),
    Stage("discrepancy-evaluation", "discrepancy_evaluation", "rigenergy.study.discrepancy.evaluation:evaluation_stage",
          "the discrepancy search on rig logs with known hidden effects (about 2.5 min)",
          target="results/discrepancy/evaluation.json", docs="docs/discrepancy.md"),
    Stage("discrepancy-evaluation-figure", "discrepancy_evaluation_figure",
          "rigenergy.study.discrepancy.figures:evaluation_figure_file",
          "the evaluation matrix's figure (results/figures/discrepancy_evaluation.png)",
          target="results/figures/discrepancy_evaluation.png", docs="docs/discrepancy.md"),
    Stage("reconcile-design", "reconcile_design", "rigenergy.study.design.reconcile:reconciliation_files",
          "energy, mass and pack of the boomer per report section, and why they differ "
          "(results/design/reconciliation.json)", docs="docs/design.md"),
    Stage("shift", "shift", "rigenergy.study.shift.stage:shift_stage",
          "a whole shift at full charging power and with the charging DP (results/shift/summary.json)",
          target="shift_all", docs="docs/shift.md"),
    Stage("shift-sizing", "shift_sizing", "rigenergy.study.shift.sizing:sizing_stage",
          "the smallest pack x charger that carries the shift (results/shift/sizing.json)", target="shift_all",
          docs="docs/shift.md"),
    Stage("shift-wind", "shift_wind", "rigenergy.study.shift.wind:wind_stage",
          "stochastic speed DP with the ventilation wind (results/shift/wind.json)", target="shift_all",
          docs="docs/shift.md"),
    Stage("shift-figures", "shift_figures", "rigenergy.study.shift.figures:write_figures",
          "the shift's figures (results/shift/*.png)", target="shift_all", docs="docs/shift.md"),
    Stage("simulate", "simulate", "rigenergy.simulation.run:simulate_stages",
          "every run of the config's simulate list, in one job (results/simulate/)", docs="docs/outputs.md"),
    Stage("simulate-patched", "simulate_patched", "rigenergy.simulation.run:simulate_stages",
          "the runs of the logged vehicles with the discrepancy model patch (only with discrepancy.apply_patch: "
          "true), in one job (results/simulate/)", docs="docs/discrepancy.md"),
    Stage("energy-breakdown", "energy_breakdown", "rigenergy.simulation.figures:write_energy_breakdown",
          "the duty cycle's energy-breakdown figure"),
    Stage("scale-to-boomer", "scale_to_boomer", "rigenergy.study.design.scaling:scale_to_boomer_files",
          "the boomer parameter set scaled from the test vehicle (results/boomer/)", docs="docs/design.md"),
    Stage("sensitivity", "sensitivity", "rigenergy.study.design.sensitivity:sensitivity_files",
          "local S_p and Sobol indices of the duty energy (results/sensitivity/)", docs="docs/design.md"),
    Stage("size-battery", "size_battery", "rigenergy.study.design.battery_sizing:size_battery_files",
          "whole subpacks for the duty cycle, the mass fixed point (results/sizing/battery.json)", docs="docs/design.md"),
    Stage("motor-requirements", "motor_requirements", "rigenergy.study.design.motor_sizing:motor_requirements_files",
          "motor requirements per configuration (results/sizing/motor_requirements.json)", docs="docs/design.md"),
    Stage("compare-configurations", "compare_configurations",
          "rigenergy.study.design.configurations:configuration_study_files",
          "configuration comparison and its robustness (results/configurations/)", docs="docs/design.md"),
    Stage("optimise-gear", "optimise_gear", "rigenergy.study.design.gear:optimise_gear_files",
          "gear-ratio optimisation, GA cross-check, Pareto front (results/gear/)", docs="docs/design.md"),
    Stage("ddp", "ddp", "rigenergy.study.ddp.stage:run_cases",
          "speed optimisation by dynamic programming, every case of the config in one job (results/ddp/)", docs="docs/ddp.md"),
    Stage("tables", "report_tables", "rigenergy.report.build:write_tables",
          "every table of the report as CSV (results/tables/)", docs="docs/report.md"),
    Stage("report", "html_report", "rigenergy.report.build:write_report",
          "the self-contained HTML report (reports/report.html)", docs="docs/report.md"),
    Stage("sweep-point", "sweep_point", "rigenergy.study.sweep.point:sweep_point_files",
          "one point of the sweep (vehicle x cycle x configuration x sample)", target="sweep", docs="README.md"),
    Stage("sweep", "sweep", "rigenergy.study.sweep.table:sweep_table_files",
          "the sweep's summary table (results/sweep/summary.csv)", target="sweep", docs="README.md"),
)

BY_NAME = {s.name: s for s in STAGES}


def stage(name: str) -> Stage:
    """The stage called ``name`` (a :class:`RigenergyError` naming the known ones otherwise)."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise RigenergyError(f"unknown stage {name!r}; the stages are {', '.join(BY_NAME)}") from None


def snakemake_command(s: Stage, cores: int = 2, *, force: bool = False, dry_run: bool = False,
                      extra: tuple[str, ...] = ()) -> list[str]:
    """The Snakemake call that brings ``s``'s outputs up to date (and what they need, nothing else)."""
    exe = shutil.which("snakemake") or str(Path(sys.executable).with_name("snakemake"))
    cmd = [exe, "--cores", str(cores), "--until", s.rule]
    if force:
        cmd += ["--forcerun", s.rule]
    if dry_run:
        cmd.append("--dry-run")
    return cmd + list(extra) + [s.target]


def run_stage(name: str, cores: int = 2, *, directory: str | Path = ".", force: bool = False, dry_run: bool = False,
              extra: tuple[str, ...] = ()) -> int:
    """Run stage ``name`` in the workflow at ``directory``; returns Snakemake's exit status."""
    s = stage(name)
    directory = Path(directory)
    if not (directory / "Snakefile").is_file():
        raise RigenergyError(f"{directory.resolve()}: no Snakefile here; run `rigenergy run` in the repository "
                             "(or give --directory)")
    cmd = snakemake_command(s, cores, force=force, dry_run=dry_run, extra=extra)
    if not Path(cmd[0]).exists():
        raise RigenergyError("snakemake is not installed: pip install -e .[workflow]")
    return subprocess.run(cmd, cwd=directory, check=False).returncode
