# Terrain head (the paper's TC protocol: 5 gait cycles per terrain, frozen backbone) transferred onto
# configs/hugadb_gpr_holdout07.yaml's model, from the same people: subject 07 stays unseen by both heads, for the
# deployment check of bench/bench_stream.py --hugadb.
# Run: exotask transfer --from runs/hugadb_gpr_holdout07/model.ckpt --task terrain
#        --config configs/hugadb_tc_holdout07.yaml --out runs/hugadb_tc_holdout07
seed: 0
tasks:
  terrain:
    attach: block2
    options: {classes: [level_walking, stair_ascent, stair_descent], hidden: [100]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  exclude_subjects: ["07"]
  options: {side: left, rate_hz: 58.8, activities: [walking, various]}
train: {optimizer: adam, lr: 1.0e-4, batch_size: 128}
transfer: {epochs: 10, freeze: all, bn_fixed: true, train_cycles: 5, keep_overlap: false}
