# snakemake --profile workflow/profiles/slurm: every run a Slurm job of its own (snakemake's
# built-in --slurm: it writes and submits the jobs itself, no sbatch script to maintain).
# Set your account and partition here or with --default-resources on the command line.
slurm: true
jobs: 100
keep-going: true
rerun-incomplete: true
latency-wait: 60
max-status-checks-per-second: 0.1
default-resources:
  - slurm_account=your_account
  - slurm_partition=your_partition
  - runtime=60
