# Terrain for a new user with the paper's pretraining: per-user calibration as configs/hugadb_tc_calibration.yaml,
# but each fold's backbone is pretrained on gait phase only, without the rotation augmentation (as in the first
# tables); K gait cycles per terrain of the person train the terrain head (Models 1/2/3, and a head trained on the
# other people then calibrated), over K = 1, 2, 5, 10, 20 for the calibrated population head.
#   exotask experiment data-efficiency --config results/hugadb-tc-calibration/config.yaml --out results/hugadb-tc-calibration
# With the shipped gait-phase settings (the rotation), as results/hugadb-tc-calibration-gpr-rotate25-toe measured:
#   ... --cycles 5 --models pretrained,population,population_calibrated --set train.augment.rotate_deg=25 \
#       --set experiment.pretrain_dir=runs/tc-pretrain-gpr-rotate25-toe --out results/hugadb-tc-calibration-gpr-rotate25-toe
base: ../../configs/hugadb_tc_calibration.yaml
train:
  augment: {rotate_deg: 0.0}
experiment:
  pretrain_task: gait_phase
  pretrain_dir: runs/hugadb-tc-calibration-pretrain
  cycles: [1, 2, 5, 10, 20]
  models: [pretrained, scratch, mlp, population, population_calibrated]
  models_at:
    pretrained: [5]
    scratch: [5]
    mlp: [5]
    population: [5]
