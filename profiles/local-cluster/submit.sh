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
# set -m: the job runs in a process group of its own, out of reach of signals to Snakemake's, as on a real cluster
# node. Not setsid: a new session is a new scheduler autogroup on Linux, which would take a full share of the CPU
# from whatever else runs in this session, whatever the niceness (tests/conftest.py runs this profile niced).
set -m
bash "$jobscript" > "$logs/$name.out" 2>&1 < /dev/null &
# the id names the process for good: its pid and its start time (clock ticks since boot), as process ids are
# reused once a busy machine has gone through its pid range
pid="$!"
started="$(cut -d' ' -f22 "/proc/$pid/stat" 2>/dev/null || echo 0)"
echo "$pid.$started"
