# Stage 1: simulate each configured vehicle over each configured cycle, in either mode.


rule simulate:
    """One vehicle over one drive cycle: the JSON summary with the loss ledger and the
    time series (one row per time step)."""
    input:
        vehicle=lambda w: config["vehicles"][w.vehicle],
        cycle=lambda w: config["cycles"][w.cycle],
        code=library_modules("simulate", "io"),
    output:
        summary="results/simulate/{vehicle}__{cycle}__{mode}.json",
        series="results/simulate/{vehicle}__{cycle}__{mode}.parquet",
    log:
        "results/logs/simulate/{vehicle}__{cycle}__{mode}.log",
    benchmark:
        "results/benchmarks/simulate/{vehicle}__{cycle}__{mode}.tsv"
    wildcard_constraints:
        vehicle=one_of(config["vehicles"]),
        cycle=one_of(config["cycles"]),
        mode=one_of(MODES),
    script:
        "../scripts/simulate.py"
