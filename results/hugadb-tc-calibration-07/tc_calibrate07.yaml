# Terrain for a new user, step 2: that head calibrated on 5 gait cycles per terrain of subject 07.
#   exotask transfer --from runs/hugadb_tc_population07/model.ckpt --task terrain --calibrate \
#       --config results/hugadb-tc-calibration-07/tc_calibrate07.yaml --out runs/hugadb_tc_calibrate07
base: ../../configs/hugadb_gpr_tc.yaml
data:
  subjects: ['07']
pipeline: {stride: 1}
train:
  schedule: constant
  epochs: 20
  augment: {rotate_deg: 0.0}
transfer:
  head: {schedule: null}
