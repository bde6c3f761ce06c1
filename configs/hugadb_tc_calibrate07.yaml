# Terrain for a new user, step 2 (issue 10): calibrate that head on 5 gait cycles per terrain of subject 07.
# Run: exotask transfer --from runs/hugadb_tc_population07/model.ckpt --task terrain --calibrate \
#        --config configs/hugadb_tc_calibrate07.yaml --out runs/hugadb_tc_calibrate07
seed: 0
tasks:
  terrain: {attach: block4, options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}}
data:
  path: ../shared/data/hugadb
  format: hugadb
  subjects: ["07"]
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
train: {optimizer: adam, lr: 1.0e-3, batch_size: 128}
transfer: {epochs: 40, lr: 1.0e-3, stride: 1, train_cycles: 5, freeze: all, bn_fixed: true}
