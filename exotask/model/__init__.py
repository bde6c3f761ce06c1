"""The model: the shared backbone (:mod:`.backbone`), the multi-task LightningModule (:mod:`.module`), shared
metrics (:mod:`.metrics`) and self-describing checkpoints (:mod:`.checkpoint`)."""
