# rigenergy: energy study of battery-electric underground drill rigs.
#
#   snakemake --cores 2 report     # reports/report.html (and what it needs)
#   snakemake --cores 2            # every result and the report (rule all)
#
# The study is configured in config/config.yaml; the library (src/rigenergy) does the work and
# the rule scripts in workflow/scripts are thin adapters.

from snakemake.utils import min_version

from rigenergy._alloc import job_environment

min_version("9.0")

# numpy's BLAS on one thread and no huge pages for its arrays, in every job this run starts, unless
# set already (rigenergy._alloc.JOB_ENVIRONMENT says why; about 5 s of CPU less in a clean run)
job_environment()


configfile: "config/config.yaml"


# common.smk checks the config against the study schema src/rigenergy/io/schemas/config.schema.yaml (the library's
# validator: one line naming the key; NaN and inf refused) and loads every vehicle and cycle file
# it names, so that `snakemake -n` fails with the same line as `rigenergy simulate`


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
# before rule all: it reads data/raw/manifest.yaml and defines ingest_targets()
include: "workflow/rules/ingest.smk"
# names the effects the model misses in the cleaned logs; defines discrepancy_targets()
include: "workflow/rules/discrepancy.smk"
# uses the manifest's logs; defines validation_targets()
include: "workflow/rules/validation.smk"
# design studies (scaling, sensitivity, sizing, configurations, gear); defines design_targets()
include: "workflow/rules/design.smk"
# speed-trajectory optimisation by dynamic programming (cases of config ddp); defines ddp_targets()
include: "workflow/rules/ddp.smk"
# a whole shift: heat, charging DP, pack x charger sizing, stochastic speed DP; defines shift_targets()
include: "workflow/rules/shift.smk"


localrules:
    all,
    report,
    sweep,
    energy_breakdown,
    html_report,
    report_tables,


rule all:
    """Every simulation result (summaries and time series), the figures and the report."""
    default_target: True
    input:
        simulate_targets("json"),
        simulate_targets("parquet"),
        "results/figures/energy_breakdown.png",
        "reports/report.html",
        ingest_targets(),
        validation_targets(),
        design_targets(),
        ddp_targets(),
        discrepancy_targets(),
        shift_targets(),


rule report:
    """The self-contained HTML report, reports/report.html."""
    input:
        "reports/report.html",


include: "workflow/rules/simulate.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/sweep.smk"

# what this DAG build learnt (imports of the library files, the config files that loaded) for the next
save_dag_cache()


onerror:
    # The last line of each failed job's log: for a rigenergy error the one line naming the file,
    # key or limit (rigenergy.io.rule.start writes it; docs/reliability.md).
    print_failed_logs(log)
