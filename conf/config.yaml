# EgoAERO configuration: the one place defaults live. DVC composes params.yaml from this file on `dvc exp run`
# (dvc config hydra.enabled true); `make params` does the same for `dvc repro`. Edit here, never params.yaml.
defaults:
  - data: default
  - synth: default
  - ingest: default
  - hand: default
  - slam: default
  - tracker: default
  - recon: default
  - assemble: default
  - contact: default
  - quality: default
  - robot: default
  - policy: default
  - score: default
  - _self_

# the Table 1 row this configuration is (conf/experiment/: +experiment=<row> sets it with the row's overrides)
experiment_name: default
