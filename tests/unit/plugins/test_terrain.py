"""The terrain plugin: labels masked outside its classes, decoding, balanced accuracy over the classes present."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from exotask_plugins.terrain import TerrainTask

from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from exotask.recordings.recording import Recording


def test_terrain_labels_mask_other_and_unknown_terrains():
    names = np.array(["level_walking", "", "running", "stair_ascent", "stair_descent", "level_walking"])
    rec = Recording(rate=50, imu=np.zeros((6, 6), np.float32), subject="s", recording_id="r", labels={"terrain": names})
    lab = TerrainTask().labels(rec)
    np.testing.assert_array_equal(lab.valid, [1, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(lab.target[lab.valid], [0, 1, 2, 0])
    custom = TerrainTask({"classes": ["stair_ascent", "running"]}).labels(rec)
    np.testing.assert_array_equal(custom.target[custom.valid], [1, 0])
    ws = WindowSet([Recording(rate=50, imu=np.random.default_rng(0).normal(size=(200, 6)).astype(np.float32),
                              subject="s", recording_id="r", labels={"terrain": np.repeat(["level_walking", "running"], 100)})],
                   {"terrain": TerrainTask()}, PipelineSettings())
    rep = ws.reports["terrain"]
    assert (rep.valid_samples, rep.total_samples) == (100, 200)  # the masked count is reported


def test_terrain_decodes_to_class_names():
    t = TerrainTask()
    out = torch.tensor([[3.0, 0, 0], [0, 0, 5.0]])
    assert t.decode(out).tolist() == ["level_walking", "stair_descent"]
    assert sorted(t.metrics()) == ["accuracy", "balanced_accuracy", "confusion", "macro_f1"]


def test_balanced_accuracy_averages_over_the_classes_present():
    m = TerrainTask().metrics()["balanced_accuracy"]
    logits = torch.tensor([[5.0, 0, 0], [5.0, 0, 0], [0, 0, 5.0], [5.0, 0, 0]])
    m.update(logits, torch.tensor([0, 0, 2, 2]))  # no stair ascent in the data
    assert float(m.compute()) == pytest.approx((1.0 + 0.5) / 2)  # torchmetrics' macro average says 0.5
