#!/usr/bin/env bash
# A stand-in for a cluster's submit command (sbatch, qsub): start the Snakemake job script as its own detached
# process in the shared working folder and print its id. The cluster-generic executor waits for the job's
# "finished"/"failed" marker files, exactly as on a cluster with a shared filesystem.
# Usage (by Snakemake): submit.sh JOBSCRIPT
set -euo pipefail
jobscript="$1"
logs=".snakemake/cluster-logs"
mkdir -p "$logs"
name="$(basename "$jobscript" .sh)"
# setsid: the job is not a child of Snakemake's process group, as on a real cluster node
setsid bash "$jobscript" > "$logs/$name.out" 2>&1 < /dev/null &
echo "$!"
