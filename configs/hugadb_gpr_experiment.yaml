# Gait phase over splits on HuGaDB (random 9:1, by recording, leave subjects out), the settings of each run:
#   exotask experiment gait-phase --data ../shared/data/hugadb
# 5 runs × 3 splits (random 9:1 over windows; by recording; leave-subjects-out, 5 folds) must fit in 30 min
# on a 2-core CPU, so each run is cheaper than configs/hugadb_gpr.yaml: a window every 16th sample (0.27 s),
# 6 epochs, and a cosine-decayed learning rate from 1e-3 (the paper: constant 1e-4) to make up for the fewer steps.
seed: 0
tasks:
  gait_phase:
    attach: block9
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
pipeline:
  window_seconds: [1.5, 1.6, 1.7]
  length: 200
  smoothing: 5
  stride: 16
split:
  kind: random
  test_fraction: 0.1
  val_fraction: 0.1
train:
  optimizer: adam
  lr: 1.0e-3
  schedule: cosine
  batch_size: 128
  epochs: 6
report: {group_by: [terrain]}   # test metrics per terrain (null: per value of every label column, activity too)
