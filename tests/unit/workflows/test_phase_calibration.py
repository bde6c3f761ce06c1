"""Gait phase for a new wearer: the gait-phase head calibrated on K of the wearer's cycles reads only those cycles'
windows, tests on windows that hold no sample of them, reports the head before and after on the same windows,
and leaves every other head and every frozen block bit-identical."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from exotask.config import DataSettings, HeadRecipe, parse_config
from exotask.data.specs import FewShotSpec
from exotask.data.windowset import WindowSet
from exotask.model.checkpoint import load_model
from exotask.workflows.calibrate import calibration_settings
from exotask.workflows.transfer import HeadModel, HeadRun, HeadWindows, train_head, transfer

TASK = "gait_phase"


def trained_samples(windows: WindowSet, ends: np.ndarray) -> np.ndarray:
    """Every sample (global index) some window of the given ends reads."""
    read = np.zeros(int(windows.offsets[-1]), dtype=bool)
    span = windows.spans.max(axis=1)[windows.end_recording[ends]]
    for e, s in zip(windows.ends[ends], span):
        read[e - s + 1 : e + 1] = True
    return read


def test_calibration_reads_only_its_cycles_and_tests_on_windows_apart_from_them(gpr, recordings):
    loaded = load_model(gpr)
    task = loaded.module.tasks[TASK]
    windows = WindowSet(recordings, {TASK: task}, loaded.pipeline.model_copy(update={"stride": 1}))
    split, _ = FewShotSpec(cycles=3).split(seed=4).make(windows, TASK)
    read = trained_samples(windows, split.train)
    cycles = np.zeros_like(read)
    cycles[windows.ends[split.train]] = True  # the training cycles' samples: every one ends a training window
    assert split.test.size and not (trained_samples(windows, split.test) & cycles).any()  # no test window holds one

    def calibrated(recs) -> dict[str, torch.Tensor]:
        ws = WindowSet(recs, {TASK: task}, windows.pipeline)
        module = load_model(gpr).module
        model = HeadModel.own(module, TASK, list(module.backbone.names), True)
        train_head(model, HeadWindows(ws, split.train), HeadRecipe(epochs=2, lr=1e-3), HeadRun(32, seed=0))
        return {k: v.clone() for k, v in module.heads[TASK].state_dict().items()}

    # the wearer's other samples replaced by noise: the calibrated head is the same, bit for bit
    noisy, rng = [], np.random.default_rng(0)
    for i, rec in enumerate(recordings):
        mine = read[windows.offsets[i] : windows.offsets[i + 1]]
        imu = rec.imu.copy()
        imu[~mine] = rng.normal(size=imu[~mine].shape).astype(imu.dtype)
        noisy.append(dataclasses.replace(rec, imu=imu))
    a, b = calibrated(recordings), calibrated(noisy)
    assert all(torch.equal(a[k], b[k]) for k in a)
    original = load_model(gpr).module.heads[TASK].state_dict()
    assert any(not torch.equal(a[k], original[k]) for k in a)  # and it did train


def test_calibrate_gait_phase_keeps_the_other_heads_and_reports_before_and_after(two_task_ckpt, tmp_path):
    raw, name = calibration_settings(two_task_ckpt, TASK, DataSettings(path=None))
    assert name == TASK and raw["transfer"]["calibrate"] is True
    raw["data"] = {"synth": {"subjects": 1, "cadences": [110], "seconds": 12.0, "seed": 21}}  # a new wearer
    raw["transfer"]["shots"] = {"cycles": 4}
    raw["transfer"]["head"].update({"epochs": 3, "stride": 1})
    result = transfer(two_task_ckpt, TASK, parse_config(raw, "test"), tmp_path / "run")
    before, after = load_model(two_task_ckpt).module, load_model(tmp_path / "run" / "model.ckpt").module
    changed = [k for k, v in before.state_dict().items() if not k.startswith(("val_metrics", "test_metrics"))
               and not torch.equal(v, after.state_dict()[k])]
    assert changed and all(k.startswith(f"heads.{TASK}.") for k in changed)  # only the gait-phase head moved
    metrics = result.metrics
    assert metrics["protocol"]["per_class"] == 4 and metrics["windows"]["test"] > 0
    assert set(metrics["before_calibration"]) == set(metrics["test"])  # the same metrics, the same windows
    assert metrics["before_calibration"]["gait_phase/rmse"] != metrics["test"]["gait_phase/rmse"]
