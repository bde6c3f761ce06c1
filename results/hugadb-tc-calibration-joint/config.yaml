# Per-user calibration with each fold's backbone pretrained jointly on gait phase and terrain of the other people
# (without the rotation augmentation), then calibrated per person as results/hugadb-tc-calibration does. Nothing
# of the person calibrated is seen before the calibration walk.
#   exotask experiment data-efficiency --config results/hugadb-tc-calibration-joint/config.yaml --out results/hugadb-tc-calibration-joint
base: ../../configs/hugadb_tc_calibration.yaml
train:
  augment: {rotate_deg: 0.0}
experiment:
  pretrain_dir: runs/hugadb-tc-calibration-pretrain-joint
  models: [pretrained, population, population_calibrated, joint_head, joint_head_calibrated]
