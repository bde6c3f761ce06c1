# Terrain from 5 gait cycles per terrain on HuGaDB (Models 1/2/3), within the pretraining subjects:
#   exotask experiment data-efficiency --config results/hugadb-tc/config.yaml --from runs/hugadb_gpr/model.ckpt --out results/hugadb-tc
# (--from: Model 1 reuses the gait-phase model of `exotask fit ... --config configs/hugadb_gpr.yaml`, trained on all
# subjects; without it, one backbone per seed is pretrained with the experiment settings below.)
base: ../../configs/paper_tc.yaml
data:
  path: ../shared/data/hugadb
  format: hugadb
  options:
    side: left
    rate_hz: 58.8
    activities: [walking, various]
pipeline: {stride: 4}
report: {group_by: [terrain]}
experiment: {pretrain_epochs: 6, pretrain_stride: 12}
