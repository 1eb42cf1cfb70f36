# Running the workflow on a SLURM cluster: `snakemake --profile profiles/slurm [target]`.
# Needs the optional plugin: `pip install snakemake-executor-plugin-slurm` (README, "On a cluster").
# Short plotting/report rules stay on the login node (`localrules` in the Snakefile).
executor: slurm
jobs: 200                 # at most this many jobs queued at once
latency-wait: 60          # shared file systems can lag
retries: 1
rerun-incomplete: true
default-resources:
  slurm_partition: "main"  # set your partition (and slurm_account if your site needs one)
  mem_mb: 2000
  runtime: 15              # minutes
  cpus_per_task: 1
set-resources:
  estimate_transmission: {mem_mb: 4000, runtime: 30, cpus_per_task: 2}
  sensitivity: {mem_mb: 8000, runtime: 30, cpus_per_task: 2}
  ingest: {mem_mb: 4000, runtime: 20}
  sweep_point: {mem_mb: 1000, runtime: 5}
set-threads:
  estimate_transmission: 2
