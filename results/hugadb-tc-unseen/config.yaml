# Terrain from 5 gait cycles per terrain on HuGaDB subjects the backbone never saw (06, 07): Model 1 pretrains one
# gait-phase backbone per seed on every other subject (6 epochs, a window every 12th sample, to fit the 30-min
# budget); terrain trains and tests on subjects 06 and 07 only.
#   exotask experiment data-efficiency --config results/hugadb-tc-unseen/config.yaml --out results/hugadb-tc-unseen
base: ../hugadb-tc/config.yaml
data:
  subjects: ['06', '07']
experiment:
  pretrain_exclude_subjects: ['06', '07']
