# talkmesh on Kubernetes through snakemake-executor-plugin-kubernetes (pip install ".[kubernetes]").
# Not run in CI (no cluster here); what each key is for is in profiles/README.md.
#   snakemake -s Snakefile --profile profiles/kubernetes
# Each job is a pod running the container image below, which must hold this repository installed
# (`pip install .`) at the same commit. Pods share no filesystem, so every file goes through object
# storage (snakemake-storage-plugin-s3): inputs given in config.yaml are read from, and results/ written
# to, the storage prefix.
executor: kubernetes
jobs: 64
container-image: registry.example.org/talkmesh:0.1.0
kubernetes-namespace: talkmesh
default-storage-provider: s3
default-storage-prefix: s3://talkmesh-runs/demo
storage-s3-endpoint-url: https://s3.example.org
latency-wait: 60
retries: 1
rerun-incomplete: true
keep-going: true
# Kubernetes schedules pods by the rules' `threads` (cpu request) and `resources: mem_mb` (memory request).
