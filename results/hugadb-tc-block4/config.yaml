# Terrain transfer attached deeper: the head on block 4 (Model 1 freezes pretrained blocks 1-4; Model 2 trains
# blocks 1-4 from scratch), 40 epochs, otherwise as results/hugadb-tc (within the pretraining subjects):
#   exotask experiment data-efficiency --config results/hugadb-tc-block4/config.yaml --from runs/hugadb_gpr/model.ckpt --out results/hugadb-tc-block4
base: ../hugadb-tc/config.yaml
tasks:
  terrain: {attach: block4}
transfer:
  head: {epochs: 40}
experiment:
  models: [pretrained, scratch]
