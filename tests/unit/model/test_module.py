"""The multi-task module: masked per-task losses and what it logs."""

from __future__ import annotations

import torch

from exotask.model.module import MultiTaskModule
from exotask.model.specs import BackboneSpec


def test_task_loss_is_not_logged_for_batches_without_its_labels(tiny_recordings):
    from exotask_plugins.gait_phase import GaitPhaseTask
    from exotask_plugins.terrain import TerrainTask

    module = MultiTaskModule(BackboneSpec(), {"gait_phase": GaitPhaseTask(), "terrain": TerrainTask()},
                             {"gait_phase": "block9", "terrain": "block2"})
    logged = {}
    module.log = lambda key, value, **kw: logged.setdefault(key, (float(value.detach()), kw.get("batch_size")))
    x = torch.zeros(4, 6, 200)
    batch = {"x": x, "target": {"gait_phase": torch.zeros(4, 2), "terrain": torch.zeros(4, dtype=torch.long)},
             "valid": {"gait_phase": torch.tensor([True, True, False, True]), "terrain": torch.zeros(4, dtype=torch.bool)}}
    module.training_step(batch, 0)
    assert "train/terrain/loss" not in logged  # 0.1 logged 0 here, biasing the epoch mean down
    assert logged["train/gait_phase/loss"][1] == 3  # weighted by its labelled samples
