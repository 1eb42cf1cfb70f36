# Stage 2: figures, the report's tables (results/tables/*.csv) and the self-contained HTML report.


rule energy_breakdown:
    """Where the battery energy of the duty cycle goes, both modes side by side."""
    input:
        **duty_summaries(),
        code=library_modules("simulation.figures"),
    output:
        report(
            "results/figures/energy_breakdown.png",
            caption="../report/energy_breakdown.rst",
            category="Energy",
        ),
    log:
        "results/logs/energy_breakdown.log",
    benchmark:
        "results/benchmarks/energy_breakdown.tsv"
    script:
        "../scripts/energy_breakdown.py"


def report_results():
    """The stage results the report and its tables are built from (by write_report's keywords)."""
    return dict(
        summaries=simulate_targets("json"),
        quality=ingest_targets("quality"),
        battery=[f for f in validation_targets() if f.startswith("results/validation/battery/")],
        torque_converter=[f for f in validation_targets() if f.startswith("results/validation/torque_converter/")],
        transmission=[f for f in validation_targets() if f == "results/estimation/transmission.json"],
        estimation_coverage=[f for f in validation_targets() if f == "results/estimation/coverage.json"],
        design=[f for f in design_targets() if f.endswith(".json")],
        discrepancy=[f for f in discrepancy_targets() if f.endswith("findings.json")],
        discrepancy_evaluation=[f for f in discrepancy_targets() if f.endswith("evaluation.json")],
        ddp=[f for f in ddp_targets() if f.endswith("summary.json")],
        shift=[f for f in shift_targets() if f.endswith(".json")],
    )


rule report_tables:
    """results/tables/<name>.csv: every table of the report, raw values, units in the headers."""
    input:
        **report_results(),
        code=library_modules("report.build"),
    output:
        directory("results/tables"),
    params:
        # only the duty block: editing the report title must not rewrite the tables
        duty=config["duty"],
    log:
        "results/logs/report_tables.log",
    script:
        "../scripts/report_tables.py"


rule html_report:
    """reports/report.html: one self-contained file (figures embedded, no network)."""
    input:
        **report_results(),
        energy_breakdown="results/figures/energy_breakdown.png",
        figures=ingest_targets("figure")
        + [f for f in validation_targets() + design_targets() + discrepancy_targets() + ddp_targets()
           + shift_targets() if f.endswith(".png")],
        # embedded in the provenance section
        config_file=workflow.configfiles[-1] if workflow.configfiles else "config/config.yaml",
        vehicle_files=sorted(set(config["vehicles"].values())),
        # linked from every table
        tables="results/tables",
        code=library_modules("report.build"),
    output:
        "reports/report.html",
    params:
        # the whole validated config: the report prints its digest, so any edit rebuilds it
        config=config,
        # Snakemake's benchmark files, read for the stage times as found (not inputs: they change
        # on every run and must not make the report rerun)
        benchmarks="results/benchmarks",
    log:
        "results/logs/report.log",
    script:
        "../scripts/report.py"
