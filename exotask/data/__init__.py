"""From recordings to what the model sees: the input pipeline (:mod:`.pipeline`), per-task labels and the
lazy window set (:mod:`.windowset`), Lightning loaders (:mod:`.loaders`), splits over window ends
(:mod:`.splits`, :mod:`.fewshot`) and their typed, serialisable specifications (:mod:`.specs`)."""
