# Terrain for a new user (issue 10), H8: the backbone of each fold is pretrained jointly on gait phase and terrain
# of the other people (multitask pretraining, the paper's framework applied to the pretraining itself), then
# calibrated per person exactly as configs/hugadb_tc_calibration_gpr.yaml does (same people, folds, cycles, seeds,
# heads and test windows). Nothing of the person calibrated is seen before the calibration walk.
# Run: exotask experiment data-efficiency --config configs/hugadb_tc_calibration_joint.yaml --out results/hugadb-tc-calibration-joint
seed: 0
tasks:
  gait_phase: {attach: block9}
  terrain:
    attach: block4
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 1}
train: {optimizer: adam, lr: 1.0e-3, schedule: cosine, batch_size: 128, epochs: 24}
transfer: {epochs: 40, lr: 1.0e-3, schedule: constant, freeze: all, bn_fixed: true, train_cycles: 5, keep_overlap: false}
experiment:
  protocol: per_subject
  pretrain_task: [gait_phase, terrain]
  calibration_subjects: ["01", "02", "03", "06", "07", "09"]
  calibration_folds: 3
  pretrain_dir: runs/hugadb-tc-calibration-pretrain-joint
  seeds: [0, 1, 2, 3, 4]
  cycles: [5]
  models: [pretrained, population, population_calibrated, joint_head, joint_head_calibrated]
  pretrain_epochs: 12
  pretrain_stride: 4
  population_stride: 4
  population_epochs: 10
  test_lengths: deployed
  curve_windows: 100
