"""Rule estimation_coverage: thin adapter around rigenergy.study.estimation.evaluation.coverage."""

from rigenergy.io.rule import start
from rigenergy.study.estimation.evaluation import coverage

sm = snakemake  # noqa: F821 (injected by Snakemake)
log = start(sm)
out = coverage(dict(sm.params.settings), sm.output[0], sm.input.scenarios, sm.params.vehicles_dir)
log.info("coverage %% per rig: %s", {k: v["coverage_pct"] for k, v in out["rigs"].items()})
