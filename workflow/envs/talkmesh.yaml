# Conda environment matching pyproject.toml, for clusters that deploy software with --sdm conda.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
