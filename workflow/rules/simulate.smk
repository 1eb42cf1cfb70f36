# Stage 1: simulate each configured vehicle over each configured cycle, in either mode: every run of
# config `simulate` in one job (one import and one kernel load for all; an edit of any run's input
# reruns the job). With `discrepancy.apply_patch: true` the vehicles the logs came from are simulated
# with the discrepancy stage's model patch (the named missing effects added to the model).

PATCHED_VEHICLES = sorted({e.vehicle_name for e in INGEST_LOGS}) if config.get("discrepancy", {}).get("apply_patch") else []
PATCH = "results/discrepancy/model_patch.yaml"


def simulate_jobs():
    """What the simulation job needs per run (rigenergy.simulation.run.simulate_stages)."""
    jobs = []
    for r in config["simulate"]:
        stem = f"results/simulate/{run_id(r['vehicle'], r['cycle'], r['mode'])}"
        job = {"vehicle": config["vehicles"][r["vehicle"]], "cycle": config["cycles"][r["cycle"]], "mode": r["mode"],
               "summary": f"{stem}.json", "series": f"{stem}.parquet"}
        if r["vehicle"] in PATCHED_VEHICLES:
            job["patch"] = PATCH
        if job not in jobs:
            jobs.append(job)
    return jobs


rule simulate:
    """Every run of config `simulate`: the JSON summary with the loss ledger and the time series
    (one row per time step) of one vehicle over one drive cycle in one mode."""
    input:
        patch=[PATCH] if any("patch" in j for j in simulate_jobs()) else [],
        vehicles=sorted({j["vehicle"] for j in simulate_jobs()}),
        cycles=sorted({j["cycle"] for j in simulate_jobs()}),
        code=library_modules("simulation.run", "io.files"),
    output:
        summaries=[j["summary"] for j in simulate_jobs()],
        series=[j["series"] for j in simulate_jobs()],
    params:
        runs=simulate_jobs(),
        trace=config.get("trace", {}),  # the trace-miss policy (rigenergy.simulation.trace)
    log:
        "results/logs/simulate.log",
    benchmark:
        "results/benchmarks/simulate.tsv"
    script:
        "../scripts/simulate.py"
