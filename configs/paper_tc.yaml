# Terrain from a few gait cycles by frozen-backbone transfer, with the paper's settings: 5 gait cycles per terrain
# train a head on block 2 of a gait-phase backbone (Adam, lr 1e-4, batch 128, 10 epochs, cross-entropy); and the
# paper's data-efficiency experiment (Models 1/2/3 over seeds and K).
#   exotask transfer --from runs/gait_phase/model.ckpt --task terrain --config configs/paper_tc.yaml
#   exotask experiment data-efficiency --config configs/paper_tc.yaml [--cycles 1,2,5,10,20]
seed: 0
tasks:
  gait_phase:
    attach: block9
  terrain:
    attach: block2
    options:
      classes: [level_walking, stair_ascent, stair_descent]
      hidden: [100]
data:
  path: null                 # the built-in synthetic set; or a folder of recordings with terrain labels
  synth: {subjects: 5, seconds: 20.0, rate: 50.0, seed: 0}
pipeline:                    # used by the experiment's GPR pretraining (transfer keeps the checkpoint's pipeline)
  window_seconds: [1.5, 1.6, 1.7]
  length: 200
  smoothing: 5
  stride: 1                  # few-shot sets are small: every sample ends a window
split:
  kind: random
train:
  optimizer: adam
  lr: 1.0e-4
  batch_size: 128
  epochs: 20                 # GPR pretraining epochs are experiment.pretrain_epochs
transfer:
  head:                      # how the new head trains
    epochs: 10
    freeze: all              # Model 1: the pretrained blocks stay fixed
    bn_fixed: true
  shots:                     # which windows train it
    cycles: 5
    keep_overlap: false      # true = the paper's protocol (test windows may share samples with training cycles)
experiment:
  seeds: [0, 1, 2, 3, 4]
  cycles: [5]
  pretrain_epochs: 10        # one GPR model per seed; fewer epochs than configs/gait_phase.yaml to fit the budget
  pretrain_stride: 6
  curve_windows: 3000
  models: [pretrained, scratch, mlp]
