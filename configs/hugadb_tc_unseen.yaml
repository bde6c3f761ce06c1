# Terrain from 5 gait cycles per terrain on HuGaDB subjects the backbone never saw (06, 07):
#   exotask experiment data-efficiency --config configs/hugadb_tc_unseen.yaml --out results/hugadb-tc-unseen
# Model 1 pretrains one gait-phase backbone per seed on every other subject (6 epochs, a window every
# 12th sample, to fit the 30-min budget); terrain trains and tests on subjects 06 and 07 only.
seed: 0
tasks:
  gait_phase: {attach: block9}
  terrain:
    attach: block2
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
  subjects: ["06", "07"]
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 4}
train: {optimizer: adam, lr: 1.0e-4, batch_size: 128, epochs: 20}
transfer: {epochs: 10, freeze: all, bn_fixed: true, train_cycles: 5, keep_overlap: false}
experiment:
  seeds: [0, 1, 2, 3, 4]
  cycles: [5]
  pretrain_epochs: 6
  pretrain_stride: 12
  curve_windows: 3000
  models: [pretrained, scratch, mlp]
  pretrain_exclude_subjects: ["06", "07"]
