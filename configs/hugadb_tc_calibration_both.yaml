# Issue 10, hypothesis 6: configs/hugadb_tc_calibration_gpr.yaml with the backbones pretrained on both legs of the
# other people (every usable leg, the right mirrored into the left frame; data.options still reads the left leg for
# the terrain heads and the tests). Same pretraining compute as the left-leg backbones: twice the recordings at
# half the window density (pretrain_stride 8 instead of 4).
# Run: exotask experiment data-efficiency --config configs/hugadb_tc_calibration_both.yaml --out results/hugadb-tc-calibration-both
seed: 0
tasks:
  gait_phase: {attach: block9}
  terrain:
    attach: block4                     # measured best for the population head (bench/bench_terrain_calibration.py)
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 1}
train: {optimizer: adam, lr: 1.0e-3, schedule: cosine, batch_size: 128, epochs: 24}   # the backbones' pretraining (epochs: experiment.pretrain_epochs)
transfer: {epochs: 40, lr: 1.0e-3, schedule: constant, freeze: all, bn_fixed: true, train_cycles: 5, keep_overlap: false}
experiment:
  protocol: per_subject
  # every person whose left-leg files hold all three terrains (11's stairs are clean on the right leg only,
  # 13 has no stair descent, 05 and 15 no stairs)
  calibration_subjects: ["01", "02", "03", "06", "07", "09"]
  calibration_folds: 3              # backbones without 01+02, 03+06, 07+09
  pretrain_dir: runs/hugadb-tc-calibration-pretrain-both
  seeds: [0, 1, 2, 3, 4]
  cycles: [5]
  models: [pretrained, population, population_calibrated]   # Models 2 and 3 do not use the backbone
  pretrain_epochs: 12
  pretrain_stride: 8
  pretrain_data_options: {side: both}
  population_stride: 4
  population_epochs: 10
  test_lengths: deployed             # the 1.6-s window a deployed model uses, at every sample
  curve_windows: 100
