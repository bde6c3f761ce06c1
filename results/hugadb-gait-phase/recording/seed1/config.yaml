seed: 1
tasks:
  gait_phase:
    attach: block9
    loss_weight: 1.0
    options: {}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options:
    side: left
    rate_hz: 58.8
    activities:
    - walking
    - various
  synth:
    subjects: 5
    terrains:
    - level_walking
    - stair_ascent
    - stair_descent
    cadences:
    - 70.0
    - 90.0
    - 110.0
    - 130.0
    seconds: 20.0
    rate: 50.0
    seed: 0
  subjects: null
  exclude_subjects: []
pipeline:
  window_seconds:
  - 1.5
  - 1.6
  - 1.7
  length: 200
  smoothing: 5
  stride: 16
  align_gravity: false
backbone:
  in_channels: 6
  in_length: 200
  blocks:
  - channels: 10
    kernel: 5
    pool: 2
  - channels: 20
    kernel: 5
    pool: 2
  - channels: 20
    kernel: 3
    pool: 1
  - channels: 30
    kernel: 3
    pool: 1
  - channels: 30
    kernel: 3
    pool: 1
  - channels: 40
    kernel: 3
    pool: 1
  - channels: 40
    kernel: 3
    pool: 1
  - channels: 50
    kernel: 3
    pool: 1
  - channels: 50
    kernel: 3
    pool: 1
split:
  kind: recording
  test_fraction: 0.1
  val_fraction: 0.1
  folds: 5
  fold: 1
train:
  optimizer: adam
  lr: 0.001
  weight_decay: 0.0
  batch_size: 128
  epochs: 6
  schedule: cosine
  checkpoint: best
  accelerator: cpu
  num_workers: 0
transfer:
  epochs: 10
  freeze: all
  bn_fixed: true
  train_cycles: 5
  train_seconds: null
  piece_seconds: 1.0
  keep_overlap: false
experiment:
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  cycles:
  - 5
  pretrain_epochs: 20
  pretrain_stride: 3
  curve_windows: 3000
  pretrain_exclude_subjects: []
  models:
  - pretrained
  - scratch
  - mlp
