# Gait phase on HuGaDB v1: left thigh IMU input, gait events from the left foot IMU (no insole in HuGaDB).
# The shipped settings before issue 11 (configs/hugadb_gpr.yaml before the rotation and the training on its
# validation part) with subject 07 held out of training, so that the deployment check (bench/bench_stream.py
# --hugadb) streams recordings of a person the model never saw.
# Run: exotask fit --tasks gait_phase --config configs/hugadb_gpr_holdout07.yaml --out runs/hugadb_gpr_holdout07
# Budget: ≤ 30 min on a 2-core CPU, hence a window every 4th sample and 24 epochs (the paper: every sample, 20),
# with a cosine-decayed learning rate from 1e-3 (the paper: constant 1e-4), which reaches a lower error in the budget.
seed: 0
tasks:
  gait_phase:
    attach: block9
data:
  path: ../shared/data/hugadb
  format: hugadb
  exclude_subjects: ["07"]
  options:
    side: left
    rate_hz: 58.8
    activities: [walking, various]   # the files with level walking and stairs
pipeline:
  window_seconds: [1.5, 1.6, 1.7]
  length: 200
  smoothing: 5
  stride: 4
split:
  kind: random
  test_fraction: 0.1
  val_fraction: 0.1
train:
  optimizer: adam
  lr: 1.0e-3
  schedule: cosine
  batch_size: 128
  epochs: 24
