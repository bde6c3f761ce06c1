# Gait phase + terrain + activity (the contrib/exotask-har plugin) on one backbone, from partially labelled HuGaDB:
# walking, various, running, standing and sitting files, left leg. Gait phase is labelled only inside
# complete gait cycles of recordings with a usable foot IMU, terrain only on level walking and stairs, activity on
# every sample. foot_required: false keeps recordings whose foot gyroscope is corrupted (listed or found) for the
# thigh-only tasks (16 people instead of 15, 882 k samples instead of 555 k).
# Training windows are drawn balanced over the activities (train.balance), so walking does not drown standing-up.
# Run: pip install -e contrib/exotask-har && exotask fit --tasks gait_phase,terrain,activity --config configs/hugadb_joint.yaml --out runs/hugadb_joint
# The table of docs/results/hugadb.md ("Activity, and three tasks on one backbone"): python bench/bench_joint.py
seed: 0
tasks:
  gait_phase: {attach: block9}
  terrain:
    attach: block4
    options: {classes: [level_walking, stair_ascent, stair_descent]}
  activity:
    attach: block4
    options:
      classes: [walking, running, going_up, going_down, sitting, sitting_down, standing_up, standing, elevator]
      merge: {elevator: [up_by_elevator, down_by_elevator]}
data:
  path: ../shared/data/hugadb
  format: hugadb
  options: {side: left, rate_hz: 58.8, activities: [walking, various, running, standing, sitting], foot_required: false}
pipeline: {window_seconds: [1.5, 1.6, 1.7], length: 200, smoothing: 5, stride: 16}
split:
  kind: subject
  # people never trained on, the same in every fit of the table: 07 has every activity, 09 and 13 stairs and
  # running, 17 standing only; 03 validates (chosen for their coverage of the classes, before any training)
  test_subjects: ["07", "09", "13", "17"]
  val_subjects: ["03"]
train: {optimizer: adam, lr: 1.0e-3, schedule: cosine, batch_size: 128, epochs: 6, weighting: sum, balance: activity}
report: {group_by: [terrain]}   # test metrics per terrain (null: per value of every label column, activity too)
