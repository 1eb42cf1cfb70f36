"""Rule discrepancy_evaluation: thin adapter around rigenergy.discrepancy_eval.evaluate."""

import logging

from rigenergy.discrepancy import Settings
from rigenergy.discrepancy_eval import evaluate
from rigenergy.discrepancy_figures import write_evaluation_figure
from rigenergy.io import write_json

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO)
ev = evaluate(Settings.from_dict(snakemake.params.settings), reduced=False, base_path=snakemake.input.scenarios,
              progress=lambda r: logging.info("%s: %s", r["case"]["name"], [e["id"] for e in r["result"]["effects"]]))
write_json(snakemake.output.json, ev)
write_evaluation_figure(ev, snakemake.output.figure)
logging.info("targets %s", ev["targets"])
