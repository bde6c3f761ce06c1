"""The paper's experiments, built on the workflows: the data-efficiency experiment (:mod:`.data_efficiency`)
and gait phase over splits (:mod:`.gait_phase`). Each declares the task plugins it needs."""
