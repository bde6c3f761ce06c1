# Per-user calibration (issue 10, first look): a terrain head trained on 5 gait cycles per terrain of subject 07,
# onto configs/hugadb_gpr_holdout07.yaml's backbone (which never saw 07), with the best head settings of
# bench/bench_calibration.py: lr 1e-3, 40 epochs, a window at every sample of the calibration cycles, block 9.
# Run: exotask transfer --from runs/hugadb_gpr_holdout07/model.ckpt --task terrain
#        --config configs/hugadb_tc_user07.yaml --out runs/hugadb_tc_user07
seed: 0
tasks:
  terrain:
    attach: block9
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  subjects: ["07"]
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
train: {optimizer: adam, lr: 1.0e-3, batch_size: 128}
transfer: {epochs: 40, freeze: all, bn_fixed: true, train_cycles: 5, keep_overlap: false, stride: 1}
