# Terrain for a new user, step 1: a terrain head trained on other people (everyone but 07 and 09, whom the backbone
# never saw), 20 gait cycles per terrain of them, on the fold backbone of the calibration protocol.
#   exotask transfer --from runs/hugadb-tc-calibration-pretrain/subjects07+09/model.ckpt --task terrain \
#       --config results/hugadb-tc-calibration-07/tc_population07.yaml --out runs/hugadb_tc_population07
base: tc_holdout07.yaml
tasks:
  terrain: {attach: block4}
data:
  exclude_subjects: ['07', 09]
train: {lr: 0.001}
transfer:
  head: {lr: 0.001, stride: 4}
  shots: {cycles: 20}
