# Terrain for a new user, measured on people it never saw: per-user calibration with the settings measured best
# (docs/results/hugadb.md, "Terrain for a new user"). For each person below, a backbone is pretrained on the other
# people only (one per fold of two): gait phase and terrain jointly, every training window seen through a randomly
# turned sensor (up to 25°). Then K gait cycles per terrain of that person calibrate the backbone's own terrain head
# (joint_head_calibrated: the best model), beside Models 1/2/3 on the same cycles per seed; every other
# terrain-labelled window of that person tests. Nothing of the person calibrated is seen before the calibration
# walk. The paper's gait-phase-only pretraining, with the head trained on other people:
# results/hugadb-tc-calibration/config.yaml.
# Run: exotask experiment data-efficiency --config configs/hugadb_tc_calibration.yaml --out results/hugadb-tc-calibration-joint-rotate25
# Time on the 2-core CPU: 48 min 37 s measured from nothing for every model, alone on the machine (three backbones
# of about 11 min; Models 1, 2, 3 and the joint heads of two people about 5 min per fold).
seed: 0
tasks:
  gait_phase:
    attach: block9
    # how `exotask calibrate` trains this head further for a new wearer or lab (stored in the checkpoint): the
    # recipe measured in docs/results/personalisation.md (lr 1e-3 overshoots; --method offset for a new lab)
    calibration: {epochs: 10, lr: 1.0e-4, schedule: constant, stride: 1}
  terrain:
    attach: block4                     # measured best for a head that transfers across people
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 1}
train:                                 # the backbones' pretraining (epochs: experiment.pretrain_epochs)
  optimizer: adam
  lr: 1.0e-3
  schedule: cosine
  batch_size: 128
  epochs: 24
  augment: {rotate_deg: 25}            # training windows only; calibration and tests see the sensor as it is
transfer:
  head: {epochs: 40, lr: 1.0e-3, schedule: constant, freeze: all, bn_fixed: true}
  shots: {cycles: 5, keep_overlap: false}
report: {group_by: [terrain]}   # test metrics per terrain (null: per value of every label column, activity too)
experiment:
  protocol: per_subject
  pretrain_task: [gait_phase, terrain]
  # every person whose left-leg files hold all three terrains (11's stairs are clean on the right leg only,
  # 13 has no stair descent, 05 and 15 no stairs)
  calibration_subjects: ["01", "02", "03", "06", "07", "09"]
  calibration_folds: 3              # backbones without 01+02, 03+06, 07+09
  pretrain_dir: runs/hugadb-tc-calibration-pretrain-joint-rotate25
  seeds: [0, 1, 2, 3, 4]
  cycles: [5]
  models: [pretrained, scratch, mlp, joint_head, joint_head_calibrated]
  pretrain_epochs: 12
  pretrain_stride: 4
  population_stride: 4
  population_epochs: 10
  test_lengths: deployed             # the 1.6-s window a deployed model uses, at every sample
  curve_windows: 100
