# talkmesh on a SLURM cluster through snakemake-executor-plugin-slurm (pip install ".[slurm]").
#   snakemake -s /path/to/talkmesh/Snakefile --directory /shared/scratch/run --profile /path/to/talkmesh/profiles/slurm
# Every rule declares `threads` and `resources: mem_mb`; SLURM gets them as --cpus-per-task and --mem.
# The working folder must be on a filesystem every node sees (the plugin assumes a shared filesystem).
# Edit the partition and account below for your site (or drop slurm_account and set slurm-no-account: true).
executor: slurm
jobs: 64                   # jobs queued at once; the frame-range chunks (flow.chunks, mmm.analysis_chunks,
                           # demo.film_chunks) are the parallel work, so raise those for long corpora too
latency-wait: 60           # seconds to wait for a job's outputs to appear on the shared filesystem
retries: 1                 # a job lost with its node is tried once more
rerun-incomplete: true     # outputs of a job killed by the scheduler are rebuilt, never taken as finished
keep-going: true
default-resources:
  slurm_partition: main
  slurm_account: talkmesh
  runtime: 60              # minutes; the long rules get more below
set-resources:
  stabilize:
    runtime: 240
  mmm_build:
    runtime: 120
  demo_record_corpus:
    runtime: 120
