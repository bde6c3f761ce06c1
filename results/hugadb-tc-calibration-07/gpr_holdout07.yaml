# Gait phase on HuGaDB with subject 07 held out of training (the shipped settings without the rotation augmentation,
# validating on 10 % and keeping the best epoch, as they were when this study ran), so that the deployment check
# (bench/bench_stream.py --hugadb) and the first per-user calibration stream recordings of a person the model never saw.
#   exotask fit --tasks gait_phase --config results/hugadb-tc-calibration-07/gpr_holdout07.yaml --out runs/hugadb_gpr_holdout07
base: ../../configs/hugadb_gpr.yaml
data:
  exclude_subjects: ['07']
split: {val_fraction: 0.1}
train:
  checkpoint: best
  augment: {rotate_deg: 0.0}
