# Per-user calibration, a first look: a terrain head trained on 5 gait cycles per terrain of subject 07, onto
# gpr_holdout07.yaml's backbone (which never saw 07), with the best head settings of bench/bench_calibration.py:
# lr 1e-3, 40 epochs, a window at every sample of the calibration cycles, block 9.
#   exotask transfer --from runs/hugadb_gpr_holdout07/model.ckpt --task terrain \
#       --config results/hugadb-tc-calibration-07/tc_user07.yaml --out runs/hugadb_tc_user07
base: tc_holdout07.yaml
tasks:
  terrain: {attach: block9}
data:
  subjects: ['07']
  exclude_subjects: []
train: {lr: 0.001}
transfer:
  head: {epochs: 40, stride: 1}
