# Stage 1: validation against the logs and transmission parameter estimation (docs/validation.md,
# thesis 3.3 and 4.1-4.2). Inputs are the cleaned logs of the ingest stage.

VAL = config.get("validation", {})
EST = config["estimation"]
LOG_VEHICLE = {e.id: str(e.vehicle_path) for e in INGEST_LOGS}


def _known(ids, key):
    missing = [i for i in ids if i not in LOG_VEHICLE]
    if missing and INGEST_IDS:
        refuse(f"{CONFIG_FILE}: key {key!r}: unknown log id(s) {missing}; the manifest has {INGEST_IDS}")
    return [i for i in ids if i in LOG_VEHICLE]


BATTERY_LOGS = INGEST_IDS if VAL.get("battery_logs", "all") == "all" else _known(VAL["battery_logs"], "validation.battery_logs")
TC_LOGS = _known(VAL.get("torque_converter_logs", []), "validation.torque_converter_logs")
FIT_LOGS = _known(EST["fit_logs"], "estimation.fit_logs")
VALIDATE_LOGS = _known(EST.get("validate_logs", []), "estimation.validate_logs")
#: How the transmission is estimated (rigenergy.study.estimation.transmission.EstimationSettings), passed
#: as params so that an edit reruns; the log choice is in the inputs.
ESTIMATION_SETTINGS = {k: v for k, v in EST.items()
                       if k not in ("fit_logs", "validate_logs", "vehicle_log", "coverage", "coverage_in_report")}


def validation_targets():
    if not INGEST_IDS:
        return []
    out = [f"results/validation/battery/{i}.json" for i in BATTERY_LOGS]
    out += [f"results/figures/battery_validation_{i}.png" for i in BATTERY_LOGS]
    if FIT_LOGS:
        out += ["results/estimation/transmission.json", "results/figures/transmission_convergence.png",
                "results/figures/transmission_objective_map.png", "results/figures/transmission_speed_fit.png"]
        out += [f"results/validation/torque_converter/{i}.json" for i in TC_LOGS]
        out += [f"results/figures/torque_converter_{i}.png" for i in TC_LOGS]
    if EST.get("coverage_in_report"):
        out += ["results/estimation/coverage.json"]
    return out


def battery_jobs():
    """What the battery validation job needs per log (rigenergy.study.validation.stage.battery_stages)."""
    return [{"log": i, "table": f"results/logs/{i}.parquet", "vehicle": LOG_VEHICLE[i],
             "json": f"results/validation/battery/{i}.json", "series": f"results/validation/battery/{i}.parquet",
             "figure": f"results/figures/battery_validation_{i}.png"} for i in BATTERY_LOGS]


if BATTERY_LOGS:

    rule validate_battery:
        """Battery model driven by the measured current and temperature vs the measured voltage and SOC,
        every log of validation.battery_logs in one job (one import for all)."""
        input:
            tables=[j["table"] for j in battery_jobs()],
            vehicles=sorted({j["vehicle"] for j in battery_jobs()}),
            code=library_modules("study.validation.stage", "io.rule"),
        output:
            json=[j["json"] for j in battery_jobs()],
            series=[j["series"] for j in battery_jobs()],
            figures=[report(j["figure"], caption="../report/battery_validation.rst", category="Validation",
                            labels={"figure": "battery", "log": j["log"]}) for j in battery_jobs()],
        params:
            logs=battery_jobs(),
        log:
            "results/logs/validate_battery.log",
        benchmark:
            "results/benchmarks/validate_battery.tsv"
        script:
            "../scripts/validate_battery.py"


rule estimate_transmission:
    """Transmission inertia, coulomb and viscous friction by GA, SLSQP and GA+SLSQP (Table 4.1)."""
    # the critical path of the study (ingest -> estimation -> discrepancy): scheduled first
    priority: 20
    input:
        fit=expand("results/logs/{log}.parquet", log=FIT_LOGS),
        validate=expand("results/logs/{log}.parquet", log=VALIDATE_LOGS),
        vehicle=LOG_VEHICLE.get(EST["vehicle_log"], "config/vehicles/test_vehicle.yaml"),
        code=library_modules("study.estimation.stage", "io.rule"),
    output:
        json="results/estimation/transmission.json",
        timings="results/estimation/timings.json",
        convergence=report("results/figures/transmission_convergence.png", caption="../report/transmission.rst",
                           category="Estimation", labels={"figure": "convergence"}),
        map=report("results/figures/transmission_objective_map.png", caption="../report/transmission.rst",
                   category="Estimation", labels={"figure": "objective map"}),
        speed_fit=report("results/figures/transmission_speed_fit.png", caption="../report/transmission.rst",
                         category="Estimation", labels={"figure": "speed before/after"}),
    params:
        fit_logs=FIT_LOGS,
        validate_logs=VALIDATE_LOGS,
        settings=ESTIMATION_SETTINGS,
    # one core: the GA's kernel may use a second thread, but reserving both made the job wait for
    # the long single-core jobs that start before it (shift sizing, DDP) and put it late on the
    # study's critical path
    threads: 1
    log:
        "results/logs/estimate_transmission.log",
    benchmark:
        "results/benchmarks/estimate_transmission.tsv"
    script:
        "../scripts/estimate_transmission.py"


rule estimation_coverage:
    """Coverage of the estimate's 95 % intervals on rig logs of known, drawn truth (own and variant
    rig, estimation.coverage; about 4 min on 2 cores; part of rule all only with
    estimation.coverage_in_report: true)."""
    input:
        scenarios="config/rig/scenarios.yaml",
        vehicles=sorted(str(p) for p in Path("config/vehicles").glob("*.yaml")),
        code=library_modules("study.estimation.evaluation", "io.rule"),
    output:
        "results/estimation/coverage.json",
    params:
        settings={k: v for k, v in EST.items() if k not in ("fit_logs", "validate_logs", "vehicle_log")},
        vehicles_dir="config/vehicles",
    log:
        "results/logs/estimation_coverage.log",
    benchmark:
        "results/benchmarks/estimation_coverage.tsv"
    script:
        "../scripts/estimation_coverage.py"


rule validate_torque_converter:
    """Pump and turbine speeds, modelled vs measured, where the lockup clutch is open (Figure 4.14)."""
    input:
        table="results/logs/{log}.parquet",
        vehicle=lambda w: LOG_VEHICLE[w.log],
        transmission="results/estimation/transmission.json",
        code=library_modules("study.validation.stage", "io.rule"),
    output:
        json="results/validation/torque_converter/{log}.json",
        figure=report("results/figures/torque_converter_{log}.png", caption="../report/torque_converter.rst",
                      category="Validation", labels={"figure": "torque converter", "log": "{log}"}),
    log:
        "results/logs/validate_torque_converter_{log}.log",
    benchmark:
        "results/benchmarks/validate_torque_converter_{log}.tsv"
    script:
        "../scripts/validate_torque_converter.py"
