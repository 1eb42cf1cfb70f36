"""Rule ddp: every speed-optimisation case -> results/ddp/<case>/trajectory.csv, summary.json and the figures."""

from rigenergy.io.rule import start
from rigenergy.study.ddp.stage import run_cases

sm = snakemake  # noqa: F821 (injected by Snakemake)
log = start(sm)
summaries = run_cases(sm.params.cases, log)
log.info("ddp: %d cases, energy %s kWh", len(summaries), {k: round(s["energy_kWh"], 4) for k, s in summaries.items()})
