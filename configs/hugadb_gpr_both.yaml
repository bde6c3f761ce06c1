# Both legs as separate recordings (side: both, the right side mirrored into the left frame), by subject:
#   exotask experiment gait-phase --config configs/hugadb_gpr_both.yaml --splits subject --out results/hugadb-gait-phase-both
# The subjects are those with left-side gait-phase labels, so the leave-subjects-out folds (and the left-leg
# test windows) are exactly those of configs/hugadb_gpr_experiment.yaml; only training adds the right legs.
seed: 0
tasks:
  gait_phase:
    attach: block9
data:
  path: ../shared/data/hugadb
  format: hugadb
  subjects: ["01", "02", "03", "05", "06", "07", "09", "13", "15"]
  options: {side: both, rate_hz: 58.8, activities: [walking, various]}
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
