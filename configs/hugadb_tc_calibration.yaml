# Terrain for a new user (issue 10): per-user calibration, leave-one-subject-out. For each person below, a
# gait-phase backbone is pretrained on everyone else; then K gait cycles per terrain of that person train the
# terrain head (Models 1/2/3 on the same cycles per seed) and every other terrain-labelled window of that person
# tests. Head settings from bench/bench_calibration.py (lr 1e-3, 40 epochs, block 9, a window at every sample).
# Run: exotask experiment data-efficiency --config configs/hugadb_tc_calibration.yaml --out results/hugadb-tc-calibration
# NOT RUN YET: no figure from it is in the docs; its running time on this machine is unmeasured.
seed: 0
tasks:
  gait_phase: {attach: block9}
  terrain:
    attach: block9
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 1}
train: {optimizer: adam, lr: 1.0e-3, batch_size: 128, epochs: 24}   # lr also of the heads (measured best)
transfer: {epochs: 40, freeze: all, bn_fixed: true, train_cycles: 5, keep_overlap: false}
experiment:
  protocol: per_subject
  calibration_subjects: ["01", "02", "03", "06", "07", "09", "11"]   # the people with clean stairs data
  seeds: [0, 1, 2, 3, 4]
  cycles: [5]
  pretrain_epochs: 6
  pretrain_stride: 12
  curve_windows: 3000
  models: [pretrained, scratch, mlp]
