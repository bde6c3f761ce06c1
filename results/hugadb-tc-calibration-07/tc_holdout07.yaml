# A terrain head (the paper's protocol: 5 gait cycles per terrain, frozen backbone) transferred onto
# gpr_holdout07.yaml's model, from the same people: subject 07 stays unseen by both heads (bench/bench_stream.py --hugadb).
#   exotask transfer --from runs/hugadb_gpr_holdout07/model.ckpt --task terrain \
#       --config results/hugadb-tc-calibration-07/tc_holdout07.yaml --out runs/hugadb_tc_holdout07
base: ../../configs/paper_tc.yaml
data:
  path: ../shared/data/hugadb
  format: hugadb
  options:
    side: left
    rate_hz: 58.8
    activities: [walking, various]
  exclude_subjects: ['07']
report: {group_by: [terrain]}
