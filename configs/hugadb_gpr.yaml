# The shipped gait-phase model of HuGaDB v1: a thigh IMU in, gait events from the foot IMU of the same leg (HuGaDB
# has no insole). The settings to start from for a model of real walks on a 2-core CPU.
#   exotask fit --tasks gait_phase --data ../shared/data/hugadb --config configs/hugadb_gpr.yaml
# Budget: ≤ 30 min on a 2-core CPU, hence a window every 4th sample and 24 epochs (the paper: every sample, 20), with
# a cosine-decayed learning rate from 1e-3 (the paper: constant 1e-4), which reaches a lower error in the budget.
# Training windows are seen through a randomly turned sensor (up to 25°): lower error on people never seen. No
# validation part: the 10 % it held train too and the last epoch is kept (the cosine schedule ends there). Figures:
# docs/results/hugadb.md.
seed: 0
tasks:
  gait_phase:
    attach: block9
    # how `exotask calibrate` trains this head further for a new wearer or lab (stored in the checkpoint): the
    # recipe measured in docs/results/personalisation.md (lr 1e-3 overshoots; --method offset for a new lab)
    calibration: {epochs: 10, lr: 1.0e-4, schedule: constant, stride: 1}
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
report: {group_by: [terrain]}   # test metrics per terrain (null: per value of every label column, activity too)
