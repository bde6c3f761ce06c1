# Terrain for a new wearer: the backbone their terrain head is calibrated on (the settings measured best in
# docs/results/hugadb.md, "Terrain for a new user"): gait phase and terrain trained jointly on everyone's
# recordings, every training window seen through a randomly turned sensor (up to 25°); the transfer settings below
# are those of the per-user calibration. This is what configs/hugadb_tc_calibration.yaml pretrains for each fold of
# people (there without the fold's people).
# 1. exotask fit --tasks gait_phase,terrain --config configs/hugadb_gpr_tc.yaml --out runs/hugadb_gpr_tc
# 2. a new person's walk, 5 gait cycles per terrain of it calibrate the terrain head, the rest tests:
#    exotask transfer --from runs/hugadb_gpr_tc/model.ckpt --task terrain --calibrate \
#        --config configs/hugadb_gpr_tc.yaml --data NEW_PERSON_FOLDER --out runs/terrain_new_person
seed: 0
tasks:
  gait_phase:
    attach: block9
    # how `exotask calibrate` trains this head further for a new wearer or lab (stored in the checkpoint): the
    # recipe measured in docs/results/personalisation.md (lr 1e-3 overshoots; --method offset for a new lab)
    calibration: {epochs: 10, lr: 1.0e-4, schedule: constant, stride: 1}
  terrain:
    attach: block4
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 4}
split: {kind: random, test_fraction: 0.1, val_fraction: 0.1}
train:
  optimizer: adam
  lr: 1.0e-3
  schedule: cosine
  batch_size: 128
  epochs: 12
  augment: {rotate_deg: 25}
transfer:
  head: {epochs: 40, lr: 1.0e-3, schedule: constant, stride: 1, freeze: all, bn_fixed: true}
  shots: {cycles: 5}
report: {group_by: [terrain]}   # test metrics per terrain (null: per value of every label column, activity too)
