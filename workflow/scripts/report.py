"""Rule html_report: reports/report.html from the summaries, the figures and the config."""

import json
import logging
import sys
from pathlib import Path

from rigenergy.io import write_text
from rigenergy.report import build_report

sm = snakemake  # noqa: F821 (injected by Snakemake)
logging.basicConfig(filename=sm.log[0], filemode="w", level=logging.INFO, format="%(levelname)s %(message)s")
sys.stderr = open(sm.log[0], "a")

summaries = {Path(p).stem: json.loads(Path(p).read_text(encoding="utf-8")) for p in sm.input.summaries}
figures = {"energy_breakdown": sm.input.energy_breakdown}
# stage_times=None: wall-clock times would make the report differ on every rerun
html = build_report(summaries, figures, sm.params.config, stage_times=None)
write_text(sm.output[0], html)
logging.info("wrote %s (%d runs, %d figures)", sm.output[0], len(summaries), len(figures))
