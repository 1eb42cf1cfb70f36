"""Rule discrepancy_calibration: thin adapter around rigenergy.study.discrepancy.calibration_record.calibration_stage
(the committed record when its inputs are unchanged, else computed; docs/discrepancy.md).

The work runs in spawned processes, which re-import this script: hence the __main__ guard."""

from rigenergy.io.rule import start
from rigenergy.study.discrepancy.calibration_record import calibration_stage


def main(sm):
    log = start(sm)
    c = calibration_stage(sm.params.settings, sm.params.calibration, sm.output[0], record_path=sm.params.record,
                          scenarios=sm.input.scenarios, vehicles=list(sm.input.vehicles),
                          vehicles_dir=sm.params.vehicles_dir, workers=sm.threads)
    log.info("largest effect-free gain %.3g; settings %s (%s)", c["largest_gain"], c["settings"], c["source"]["kind"])


if __name__ == "__main__":
    main(snakemake)  # noqa: F821 (injected by Snakemake)
