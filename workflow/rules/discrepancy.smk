# Stage: the discrepancy workflow (docs/discrepancy.md). Inputs: the cleaned logs of the ingest
# stage and, when the estimation stage runs, its transmission estimate (the "current model").

from rigenergy.study.discrepancy.calibration_record import RECORD as CAL_RECORD
from rigenergy.study.discrepancy.calibration_record import SCENARIOS as CAL_SCENARIOS
from rigenergy.study.discrepancy.calibration_record import VEHICLES as CAL_VEHICLES
from rigenergy.study.discrepancy.calibration_record import VEHICLES_DIR as CAL_VEHICLES_DIR
from rigenergy.study.discrepancy.calibration_record import status as cal_status
from rigenergy.study.discrepancy.settings import WORKFLOW_KEYS, validated_block

#: The config's block, checked by the config schema (which refers to the packaged
#: rigenergy/io/schemas/discrepancy.schema.yaml) and its defaults filled from that schema.
DSC = validated_block(config, "config/config.yaml")
#: The search settings (rigenergy.study.discrepancy.settings.Settings), passed as params so that an edit reruns.
DSC_SETTINGS = {k: v for k, v in DSC.items() if k not in WORKFLOW_KEYS}
DSC_CALIBRATION = DSC["calibration"]
DSC_TRANSMISSION = ["results/estimation/transmission.json"] if config["estimation"].get("fit_logs") else []
#: Whether the committed calibration record matches its inputs (then the job only copies it: one thread,
#: so that it need not wait for both cores to be free, which kept the critical path waiting behind
#: every running job; otherwise it computes the calibration on two).
DSC_CALIBRATION_FRESH = cal_status(DSC_SETTINGS, DSC_CALIBRATION, CAL_RECORD)["fresh"]


def discrepancy_targets():
    if not INGEST_IDS:
        return []
    return ["results/discrepancy/findings.json", "results/discrepancy/model_patch.yaml",
            "results/discrepancy/calibration.json",
            "results/figures/discrepancy_residuals.png", "results/figures/discrepancy_waterfall.png"] + (
        ["results/discrepancy/evaluation.json", "results/figures/discrepancy_evaluation.png"]
        if DSC.get("evaluation_in_report") else [])


rule discrepancy:
    """Find where model and logs disagree, name the missing effects, write the model patch."""
    # the critical path of the study (ingest -> estimation -> discrepancy): scheduled first
    priority: 20
    input:
        tables=expand("results/logs/{log}.parquet", log=INGEST_IDS),
        vehicles=sorted({str(e.vehicle_path) for e in INGEST_LOGS}),
        transmission=DSC_TRANSMISSION,
        calibration="results/discrepancy/calibration.json",
        code=library_modules("study.discrepancy.stage"),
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
        source_of={e.id: getattr(e, "source", None) for e in INGEST_LOGS},
        settings=DSC_SETTINGS,
    threads: 1  # one process (its script starts no workers); on the critical path, so it may not wait for two cores
    log:
        "results/logs/discrepancy.log",
    benchmark:
        "results/benchmarks/discrepancy.tsv"
    script:
        "../scripts/discrepancy.py"


rule discrepancy_calibration:
    """Effect-free rig logs (seeds of discrepancy.calibration) set the margin, the structured-residual
    thresholds and the gap floors of the discrepancy stage (docs/discrepancy.md). The committed record
    data/calibration/discrepancy_calibration.json is used while the fingerprint of these inputs
    matches it; otherwise the job computes the calibration and logs how to refresh the record."""
    # on the critical path (rule discrepancy needs it), and instant while the committed record is fresh
    priority: 20
    input:
        scenarios=CAL_SCENARIOS,
        vehicles=list(CAL_VEHICLES),
        # the committed record, when there is one: a refreshed record reruns the job
        record=[CAL_RECORD] if Path(CAL_RECORD).is_file() else [],
        code=library_modules("study.discrepancy.calibration_record"),
    output:
        "results/discrepancy/calibration.json",
    params:
        settings=DSC_SETTINGS,
        calibration=DSC_CALIBRATION,
        record=CAL_RECORD,
        vehicles_dir=CAL_VEHICLES_DIR,
    threads: 1 if DSC_CALIBRATION_FRESH else 2
    log:
        "results/logs/discrepancy_calibration.log",
    benchmark:
        "results/benchmarks/discrepancy_calibration.tsv"
    script:
        "../scripts/discrepancy_calibration.py"


rule discrepancy_evaluation:
    """The evaluation matrix on rig logs with known hidden effects (about 2 min on 2 cores; part of
    `all` and the report only with discrepancy.evaluation_in_report: true)."""
    input:
        scenarios="config/rig/scenarios.yaml",
        calibration="results/discrepancy/calibration.json",
        code=library_modules("study.discrepancy.evaluation"),
    output:
        "results/discrepancy/evaluation.json",
    params:
        settings=DSC_SETTINGS,
    threads: 2
    log:
        "results/logs/discrepancy_evaluation.log",
    script:
        "../scripts/discrepancy_evaluation.py"


rule discrepancy_evaluation_figure:
    """The evaluation figure: true effect against the first named effect, and each acceptance
    criterion against its target (from results/discrepancy/evaluation.json)."""
    input:
        "results/discrepancy/evaluation.json",
        code=library_modules("study.discrepancy.figures"),
    output:
        "results/figures/discrepancy_evaluation.png",
    log:
        "results/logs/discrepancy_evaluation_figure.log",
    script:
        "../scripts/discrepancy_evaluation_figure.py"
