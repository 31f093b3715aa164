# Every job as a separate process on one shared filesystem, through the cluster-generic executor plugin:
# what CI runs to show the workflow works on a cluster (tests/test_scale.py). `submit.sh` is found beside
# this file. Run from any working folder:
#   snakemake -s /path/to/talkmesh/Snakefile --profile /path/to/talkmesh/profiles/local-cluster
executor: cluster-generic
cluster-generic-submit-cmd: submit.sh
jobs: 2                 # jobs at once (each declares its threads); this machine has 2 cores
latency-wait: 30        # seconds to wait for outputs to appear on the shared filesystem
seconds-between-status-checks: 1  # the markers are local files: check often (a real cluster's default is 10)
rerun-incomplete: true
printshellcmds: false
