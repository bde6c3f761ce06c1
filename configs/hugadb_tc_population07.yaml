# Terrain for a new user, step 1 (issue 10): a terrain head trained on other people (everyone but 07 and 09,
# whom the backbone never saw), 20 gait cycles per terrain of them, on the fold backbone of the calibration protocol.
# Run: exotask transfer --from runs/hugadb-tc-calibration-pretrain/subjects07+09/model.ckpt --task terrain \
#        --config configs/hugadb_tc_population07.yaml --out runs/hugadb_tc_population07
seed: 0
tasks:
  terrain: {attach: block4, options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}}
data:
  path: ../shared/data/hugadb
  format: hugadb
  exclude_subjects: ["07", "09"]
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
train: {optimizer: adam, lr: 1.0e-3, batch_size: 128}
transfer: {epochs: 10, lr: 1.0e-3, stride: 4, train_cycles: 20, freeze: all, bn_fixed: true}
