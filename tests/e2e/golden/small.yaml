# The settings the golden commands share (bench/golden.py): two simulated people walking on three terrains,
# a window every 4th sample, one epoch of gait phase at a learning rate of 1e-3.
seed: 2
data:
  synth: {subjects: 2, cadences: [100], seconds: 10.0, seed: 5}
pipeline: {stride: 4}
train: {epochs: 1, batch_size: 64, lr: 0.001}
