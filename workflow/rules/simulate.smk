# Stage 1: simulate each configured vehicle over each configured cycle, in either mode: every run of
# config `simulate` in one job (one import and one kernel load for all; an edit of any run's input
# reruns the job). With `discrepancy.apply_patch: true` the vehicles the logs came from are simulated
# with the discrepancy stage's model patch (the named missing effects added to the model), in a job
# of their own (rule simulate_patched), so that the other vehicles' runs do not wait for the
# discrepancy stage nor rerun when the patch changes.

PATCHED_VEHICLES = sorted({e.vehicle_name for e in INGEST_LOGS}) if config.get("discrepancy", {}).get("apply_patch") else []
PATCH = "results/discrepancy/model_patch.yaml"


def simulate_jobs(patched=None):
    """What the simulation job needs per run (rigenergy.simulation.run.simulate_stages); ``patched``
    True / False: only the runs with / without the model patch (None: all)."""
    jobs = []
    for r in config["simulate"]:
        stem = f"results/simulate/{run_id(r['vehicle'], r['cycle'], r['mode'])}"
        job = {"vehicle": config["vehicles"][r["vehicle"]], "cycle": config["cycles"][r["cycle"]], "mode": r["mode"],
               "summary": f"{stem}.json", "series": f"{stem}.parquet"}
        if r["vehicle"] in PATCHED_VEHICLES:
            job["patch"] = PATCH
        if job not in jobs and (patched is None or ("patch" in job) == patched):
            jobs.append(job)
    return jobs


rule simulate:
    """Every run of config `simulate`: the JSON summary with the loss ledger and the time series
    (one row per time step) of one vehicle over one drive cycle in one mode."""
    priority: 5  # one of the three longest jobs off the critical path: started before the short ones
    input:
        vehicles=sorted({j["vehicle"] for j in simulate_jobs(False)}),
        cycles=sorted({j["cycle"] for j in simulate_jobs(False)}),
        code=library_modules("simulation.run", "io.files"),
    output:
        summaries=[j["summary"] for j in simulate_jobs(False)],
        series=[j["series"] for j in simulate_jobs(False)],
    params:
        runs=simulate_jobs(False),
        trace=config.get("trace", {}),  # the trace-miss policy (rigenergy.simulation.trace)
    log:
        "results/logs/simulate.log",
    benchmark:
        "results/benchmarks/simulate.tsv"
    script:
        "../scripts/simulate.py"


if simulate_jobs(True):

    # rule simulate with the patch as an input and the patched runs (the same script and settings)
    use rule simulate as simulate_patched with:
        input:
            patch=PATCH,
            vehicles=sorted({j["vehicle"] for j in simulate_jobs(True)}),
            cycles=sorted({j["cycle"] for j in simulate_jobs(True)}),
            code=library_modules("simulation.run", "io.files"),
        output:
            summaries=[j["summary"] for j in simulate_jobs(True)],
            series=[j["series"] for j in simulate_jobs(True)],
        params:
            runs=simulate_jobs(True),
            trace=config.get("trace", {}),
        log:
            "results/logs/simulate_patched.log",
        benchmark:
            "results/benchmarks/simulate_patched.tsv"
