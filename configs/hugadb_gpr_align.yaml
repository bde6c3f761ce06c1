# The gait-phase experiment with the mounting correction (pipeline.align_gravity: each recording's thigh IMU
# rotated so that its gravity lies along -x), by subject; otherwise configs/hugadb_gpr_experiment.yaml:
#   exotask experiment gait-phase --config configs/hugadb_gpr_align.yaml --splits subject --out results/hugadb-gait-phase-align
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
  align_gravity: true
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
