"""Rule sweep_point: thin adapter around rigenergy.sweep.sweep_point."""

import logging

from rigenergy.io import write_json
from rigenergy.sweep import sweep_point

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO)
w = snakemake.wildcards
out = sweep_point(snakemake.input.vehicle, snakemake.input.cycle, w.configuration, int(w.sample),
                  dict(snakemake.params.ranges), snakemake.params.seed)
write_json(snakemake.output[0], out)
logging.info("point %s: %s", snakemake.output[0], out["infeasible"] or "ok")
