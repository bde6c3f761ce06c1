"""Sensor-frame augmentation of training windows (exotask.data.augment): what it does to a window, that it is
reproducible, and that only training batches get it."""

import numpy as np
import pytest
import torch
from exotask_plugins.gait_phase import GaitPhaseTask

from exotask.config import parse_config
from exotask.data.augment import AugmentSettings, augment_windows, batch_rng, rotations
from exotask.data.loaders import IndexDataModule
from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from exotask.errors import ConfigError
from exotask.recordings.synth import SynthSettings, generate


def test_rotations_are_proper_and_within_the_largest_angle():
    r = rotations(500, 15.0, np.random.default_rng(0))
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    angle = np.degrees(np.arccos(np.clip((np.trace(r, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert angle.max() <= 15.0 + 1e-9 and angle.max() > 14.0 and angle.min() < 1.0


def test_a_window_is_turned_as_one_rigid_sensor_and_re_gained():
    rng = np.random.default_rng(1)
    w = rng.normal(size=(8, 50, 6)).astype(np.float32)
    turned = augment_windows(w, AugmentSettings(rotate_deg=30), np.random.default_rng(2))
    for part in (slice(0, 3), slice(3, 6)):  # norms kept sample by sample: a rotation, not a mix of channels
        np.testing.assert_allclose(np.linalg.norm(turned[..., part], axis=-1), np.linalg.norm(w[..., part], axis=-1),
                                   rtol=1e-5)
    # acc and gyro turned by the same rotation: the angle between them is kept
    cos = lambda x: (x[..., :3] * x[..., 3:]).sum(-1)  # noqa: E731
    np.testing.assert_allclose(cos(turned), cos(w), rtol=1e-4, atol=1e-4)
    assert not np.allclose(turned, w)
    gained = augment_windows(w, AugmentSettings(gain=0.2), np.random.default_rng(3))
    ratio = gained / w
    assert np.allclose(ratio[..., :3], ratio[:, :1, :1], rtol=1e-5)  # one acc gain per window
    assert (np.abs(ratio - 1) <= 0.2 + 1e-6).all() and not np.allclose(ratio[..., 0], ratio[..., 3])
    with pytest.raises(ValueError, match="6 IMU channels"):
        augment_windows(w[..., :4], AugmentSettings(gain=0.1), np.random.default_rng(0))


def test_only_training_batches_are_augmented_and_the_same_run_draws_the_same():
    recs = generate(SynthSettings(subjects=2, terrains=["level_walking"], cadences=[100], seconds=8, seed=0))
    ws = WindowSet(recs, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=8))
    idx = np.arange(min(len(ws), 64))
    turn = AugmentSettings(rotate_deg=20, gain=0.1)
    dm = IndexDataModule(ws, idx, idx, idx, batch_size=16, seed=5, augment=turn)
    train, val, test = (next(iter(loader)) for loader in (dm.train_dataloader(), dm.val_dataloader(), dm.test_dataloader()))
    plain = ws.batch(train["window"].numpy())
    assert not torch.allclose(train["x"], plain["x"])  # the training batch is turned
    torch.testing.assert_close(train["target"]["gait_phase"], plain["target"]["gait_phase"])  # labels are not
    torch.testing.assert_close(val["x"], ws.batch(val["window"].numpy())["x"])  # validation and test are not
    torch.testing.assert_close(test["x"], ws.batch(test["window"].numpy())["x"])
    gain_only = ws.batch(train["window"].numpy(), AugmentSettings(gain=0.3), 5)  # min-max scaling removes a gain:
    torch.testing.assert_close(gain_only["x"], plain["x"], rtol=1e-4, atol=1e-4)  # the backbone cannot see it,
    assert not torch.allclose(gain_only["scale"], plain["scale"])  # window_scale heads can
    again = ws.batch(train["window"].numpy(), turn, 5)  # a replayed (resumed) epoch replays its draws
    torch.testing.assert_close(train["x"], again["x"])
    other = ws.batch(train["window"].numpy(), turn, 6)
    assert not torch.allclose(train["x"], other["x"])
    assert batch_rng(5, np.arange(4)).random() == batch_rng(5, np.arange(4)).random()


def test_config_bounds():
    cfg = parse_config({"train": {"augment": {"rotate_deg": 15, "gain": 0.1}}}, "test")
    assert cfg.train.augment.active and not parse_config({}, "test").train.augment.active
    with pytest.raises(ConfigError, match="rotate_deg"):
        parse_config({"train": {"augment": {"rotate_deg": 200}}}, "test")
