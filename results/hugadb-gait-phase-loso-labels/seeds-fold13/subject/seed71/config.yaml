seed: 71
tasks:
  gait_phase:
    attach: block9
    loss_weight: 1.0
    options:
      fsp_percent: 40.0
      contact:
        fsr_on: 0.2
        fsr_off: 0.1
        min_stance_s: 0.2
        min_swing_s: 0.15
        max_cycle_s: 3.0
        max_cycle_ratio: 1.6
        stance_range:
        - 0.35
        - 0.85
        foot:
          still_gyro: 0.6
          still_acc: 1.5
          still_s: 0.08
          lowpass_hz: 10.0
          peak_fraction: 0.2
          min_peak: 1.0
          min_stride_s: 0.5
          search_s: 0.5
          fo_fraction: 0.7
          fs_fraction: 0.7
          fs_min_trough: 0.5
          fs_end_fraction: 0.1
          toe_prominence: 1.0
          toe_peak_fraction: 0.3
          toe_dip_fraction: 0.1
          toe_gap_s: 0.4
          edge_fraction: 0.0
          pivot_fraction: 0.0
        foot_off_shift_s: 0.0
        foot_strike_shift_s: 0.0
      hidden:
      - 100
      dropout: 0.0
    window_scale: false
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
    contact: fsr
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
  kind: subject
  test_fraction: 0.1
  val_fraction: 0.0
  folds: 8
  fold: 7
  test_subjects: null
  val_subjects: null
train:
  optimizer: adam
  lr: 0.001
  weight_decay: 0.0
  schedule: cosine
  batch_size: 128
  epochs: 6
  checkpoint: last
  accelerator: cpu
  devices: 1
  strategy: auto
  precision: 32-true
  num_nodes: 1
  loggers: []
  num_workers: 0
  weighting: null
  balance: null
  augment:
    rotate_deg: 25.0
    gain: 0.0
transfer:
  head:
    epochs: 10
    lr: null
    weight_decay: null
    schedule: null
    freeze: all
    bn_fixed: true
    stride: null
    augment:
      rotate_deg: 0.0
      gain: 0.0
    transitions: 0
  shots:
    by: cycles
    cycles: 5
    seconds: null
    piece_seconds: 1.0
    held_back: 0
    keep_overlap: false
    windows: all
    contact:
      fsr_on: 0.2
      fsr_off: 0.1
      min_stance_s: 0.2
      min_swing_s: 0.15
      max_cycle_s: 3.0
      max_cycle_ratio: 1.6
      stance_range:
      - 0.35
      - 0.85
      foot:
        still_gyro: 0.6
        still_acc: 1.5
        still_s: 0.08
        lowpass_hz: 10.0
        peak_fraction: 0.2
        min_peak: 1.0
        min_stride_s: 0.5
        search_s: 0.5
        fo_fraction: 0.7
        fs_fraction: 0.7
        fs_min_trough: 0.5
        fs_end_fraction: 0.1
        toe_prominence: 1.0
        toe_peak_fraction: 0.3
        toe_dip_fraction: 0.1
        toe_gap_s: 0.4
        edge_fraction: 0.0
        pivot_fraction: 0.0
      foot_off_shift_s: 0.0
      foot_strike_shift_s: 0.0
  calibrate: false
report:
  group_by:
  - terrain
experiment: {}
