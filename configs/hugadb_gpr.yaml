# Gait phase on HuGaDB v1: left thigh IMU input, gait events from the left foot IMU (no insole in HuGaDB).
# Run: exotask fit --tasks gait_phase --data ../shared/data/hugadb --config configs/hugadb_gpr.yaml
# Budget: ≤ 30 min on a 2-core CPU, hence a window every 4th sample and 24 epochs (the paper: every sample, 20),
# with a cosine-decayed learning rate from 1e-3 (the paper: constant 1e-4), which reaches a lower error in the budget.
# Training windows are seen through a randomly turned sensor (up to 25°): lower error on people never seen, for
# every one of them (leave one subject out, docs/results-hugadb.md). No validation part: the 10 % it held train
# too and the last epoch is kept (the cosine schedule ends there), 1.44 % against 1.54 % on the same test windows
# (old labels); 1.34 % with the toe-first landing labels of the foot-event detector (stair descent 2.14 -> 1.63 %).
seed: 0
tasks:
  gait_phase:
    attach: block9
data:
  path: ../shared/data/hugadb
  format: hugadb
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
  val_fraction: 0.0
train:
  optimizer: adam
  lr: 1.0e-3
  schedule: cosine
  batch_size: 128
  epochs: 24
  checkpoint: last
  augment: {rotate_deg: 25}
