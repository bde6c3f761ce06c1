# Per-user calibration with gait-phase backbones pretrained on both legs of the other people (every usable leg, the
# right mirrored into the left frame; data.options still reads the left leg for the terrain heads and the tests).
# Same pretraining compute as the left-leg backbones: twice the recordings at half the window density.
#   exotask experiment data-efficiency --config results/hugadb-tc-calibration-both/config.yaml --out results/hugadb-tc-calibration-both
base: ../../configs/hugadb_tc_calibration.yaml
train:
  augment: {rotate_deg: 0.0}
experiment:
  pretrain_task: gait_phase
  pretrain_dir: runs/hugadb-tc-calibration-pretrain-both
  pretrain_stride: 8
  pretrain_data_options: {side: both}
  models: [pretrained, population, population_calibrated]
