# Stage: the discrepancy workflow (docs/discrepancy.md). Inputs: the cleaned logs of the ingest
# stage and, when the estimation stage runs, its transmission estimate (the "current model").

DSC = config.get("discrepancy", {})
DSC_SETTINGS = {k: v for k, v in DSC.items() if k != "apply_patch"}
DSC_TRANSMISSION = ["results/estimation/transmission.json"] if config["estimation"].get("fit_logs") else []


def discrepancy_targets():
    if not INGEST_IDS:
        return []
    return ["results/discrepancy/findings.json", "results/discrepancy/model_patch.yaml",
            "results/figures/discrepancy_residuals.png", "results/figures/discrepancy_waterfall.png"]


rule discrepancy:
    """Find where model and logs disagree, name the missing effects, write the model patch."""
    input:
        tables=expand("results/logs/{log}.parquet", log=INGEST_IDS),
        vehicles=sorted({str(e.vehicle_path) for e in INGEST_LOGS}),
        transmission=DSC_TRANSMISSION,
        code=library_modules("discrepancy", "discrepancy_figures"),
    output:
        findings="results/discrepancy/findings.json",
        patch="results/discrepancy/model_patch.yaml",
        residuals=report("results/figures/discrepancy_residuals.png", caption="../report/discrepancy.rst",
                         category="Discrepancy", labels={"figure": "residuals before/after"}),
        waterfall=report("results/figures/discrepancy_waterfall.png", caption="../report/discrepancy.rst",
                         category="Discrepancy", labels={"figure": "RMS gap waterfall"}),
    params:
        ids=INGEST_IDS,
        vehicle_of={e.id: str(e.vehicle_path) for e in INGEST_LOGS},
        settings=DSC_SETTINGS,
    threads: 2
    log:
        "results/logs/discrepancy.log",
    benchmark:
        "results/benchmarks/discrepancy.tsv"
    script:
        "../scripts/discrepancy.py"


rule discrepancy_evaluation:
    """The evaluation matrix on rig logs with known hidden effects (minutes; not part of `all`)."""
    input:
        scenarios="config/rig/scenarios.yaml",
        code=library_modules("discrepancy_eval", "discrepancy", "discrepancy_figures", "rig"),
    output:
        json="results/discrepancy/evaluation.json",
        figure="results/figures/discrepancy_evaluation.png",
    params:
        settings=DSC_SETTINGS,
    log:
        "results/logs/discrepancy_evaluation.log",
    script:
        "../scripts/discrepancy_evaluation.py"
