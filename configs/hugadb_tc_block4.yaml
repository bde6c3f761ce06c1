# Terrain transfer attached deeper: the TC head on block 4 (Model 1 freezes pretrained blocks 1-4; Model 2 trains
# blocks 1-4 from scratch), 40 epochs, otherwise as configs/hugadb_tc.yaml (within the pretraining subjects):
#   exotask experiment data-efficiency --config configs/hugadb_tc_block4.yaml --from runs/hugadb_gpr/model.ckpt --out results/hugadb-tc-block4
seed: 0
tasks:
  gait_phase: {attach: block9}
  terrain:
    attach: block4
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 4}
train: {optimizer: adam, lr: 1.0e-4, batch_size: 128, epochs: 20}
transfer: {epochs: 40, freeze: all, bn_fixed: true, train_cycles: 5, keep_overlap: false}
experiment:
  seeds: [0, 1, 2, 3, 4]
  cycles: [5]
  pretrain_epochs: 6
  pretrain_stride: 12
  curve_windows: 3000
  models: [pretrained, scratch]
