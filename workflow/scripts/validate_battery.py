"""Rule validate_battery: thin adapter around rigenergy.study.validation.stage.battery_stages (every log)."""

from rigenergy.io.rule import start
from rigenergy.study.validation.stage import battery_stages

sm = snakemake  # noqa: F821 (injected by Snakemake)
log = start(sm)
for log_id, summary in battery_stages(sm.params.logs).items():
    log.info("%s: voltage RMS %.3f V, SOC end residual %.3f %%-points", log_id, summary["voltage_rms_V"],
             summary["soc_end_residual_pct"])
