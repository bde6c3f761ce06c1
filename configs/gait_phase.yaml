# Gait phase with the paper's settings (Kim et al.'s hyper-parameters): the first model to train, on the built-in
# synthetic set or a folder of your recordings. Adam, lr 1e-4, batch 128, 20 epochs, MSE on (cos, sin); backbone:
# the paper's Table 1 (the default block spec).
#   exotask fit --tasks gait_phase --config configs/gait_phase.yaml [--data DIR]
seed: 0
tasks:
  gait_phase:
    attach: block9          # the paper's GPR head reads the last block
    loss_weight: 1.0
    options:
      fsp_percent: 40.0     # FSP (foot stepping point) = 40 %, FLP (foot lifting point) = 0 %
      hidden: [100]
      contact: {fsr_on: 0.2, fsr_off: 0.1, min_stance_s: 0.2, min_swing_s: 0.15, max_cycle_s: 3.0}
data:
  path: null                # null: the built-in synthetic set below; or a folder of CSV recordings
  synth: {subjects: 5, seconds: 20.0, rate: 50.0, seed: 0}
pipeline:
  window_seconds: [1.5, 1.6, 1.7]   # one augmented copy per length
  length: 200
  smoothing: 5
  stride: 3                 # a window ends every 3rd sample (60 ms at 50 Hz) to keep an epoch short on a CPU
split:
  kind: random              # the paper's random 9:1; also: recording, subject
  test_fraction: 0.1
  val_fraction: 0.1
train:
  optimizer: adam
  lr: 1.0e-4
  schedule: constant        # the paper; cosine decays the rate to 0 over the run
  batch_size: 128
  epochs: 20
  checkpoint: best
