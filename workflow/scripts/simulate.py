"""Rule simulate: every run of config `simulate` -> its JSON summary and Parquet time series."""

from rigenergy.io.rule import start
from rigenergy.simulation.run import simulate_stages

sm = snakemake  # noqa: F821 (injected by Snakemake)
log = start(sm)
summaries = simulate_stages(sm.params.runs, trace=dict(sm.params.trace))  # trace-miss policy of config `trace`
for run, summary in zip(sm.params.runs, summaries):
    log.info("simulate %s over %s in mode %s: battery energy %.4f kWh, ledger residual %.3g kWh", run["vehicle"],
             run["cycle"], run["mode"], summary["battery_energy_kWh"], summary["ledger"]["residual_kWh"])
