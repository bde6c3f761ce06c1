# Terrain for a new user (issue 10), the paper's pretraining: per-user calibration. For each person below, a gait-phase backbone is
# pretrained on the other people (one per fold of two); then K gait cycles per terrain of that person train the
# terrain head (Models 1/2/3, and a head trained on the other people then calibrated, on the same cycles per seed)
# and every other terrain-labelled window of that person tests. Head settings measured by
# bench/bench_terrain_calibration.py (lr 1e-3, 40 epochs, a window at every sample, block 4).
# Run: exotask experiment data-efficiency --config configs/hugadb_tc_calibration_gpr.yaml --out results/hugadb-tc-calibration
# Time on the 2-core CPU: see docs/results-hugadb.md ("Terrain for a new user"); --cycles 5 runs the K = 5 table alone.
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
  pretrain_dir: runs/hugadb-tc-calibration-pretrain   # shared by the runs of issue 10's table
  seeds: [0, 1, 2, 3, 4]
  cycles: [1, 2, 5, 10, 20]
  models: [pretrained, scratch, mlp, population, population_calibrated]
  models_at: {pretrained: [5], scratch: [5], mlp: [5], population: [5]}   # the K sweep: the calibrated population head
  pretrain_epochs: 12
  pretrain_stride: 4
  population_stride: 4
  population_epochs: 10
  test_lengths: deployed             # the 1.6-s window a deployed model uses, at every sample
  curve_windows: 100
