# Gait phase over splits with both legs as separate recordings (side: both, the right side mirrored into the left
# frame), by subject. The subjects are those with left-side gait-phase labels, so the leave-subjects-out folds (and
# the left-leg test windows) are exactly those of configs/hugadb_gpr_experiment.yaml; only training adds the right legs.
#   exotask experiment gait-phase --config results/hugadb-gait-phase-both/config.yaml --splits subject --out results/hugadb-gait-phase-both
base: ../../configs/hugadb_gpr_experiment.yaml
data:
  options: {side: both}
  subjects: ['01', '02', '03', '05', '06', '07', 09, '13', '15']
