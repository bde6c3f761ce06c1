# Gait phase and terrain trained jointly on one backbone (the paper's multitask model): every window trains the
# tasks its end sample has labels for; the loss is the sum of the per-task masked means (train.weighting for others).
#   exotask fit --tasks gait_phase,terrain --config configs/joint.yaml [--data DIR]
seed: 0
tasks:
  gait_phase:
    attach: block9
    loss_weight: 1.0
  terrain:
    attach: block2          # the paper's TC head position; the heads share blocks 1-2
    loss_weight: 1.0
    options:
      classes: [level_walking, stair_ascent, stair_descent]
data:
  path: null
  synth: {subjects: 5, seconds: 20.0, rate: 50.0, seed: 0}
pipeline:
  window_seconds: [1.5, 1.6, 1.7]
  length: 200
  smoothing: 5
  stride: 3
split:
  kind: random
  test_fraction: 0.1
  val_fraction: 0.1
train:
  optimizer: adam
  lr: 1.0e-4
  batch_size: 128
  epochs: 20
