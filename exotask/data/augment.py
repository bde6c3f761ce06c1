"""Training-time augmentation of the sensor frame: each training window seen as if the IMU sat a little turned
and read with a slightly different gain, so that a model does not learn one person's strap.

A window's accelerometer and gyroscope are rotated together by one random rotation (a uniformly random axis, an
angle uniform in [0, ``rotate_deg``]) and each is scaled by its own gain, uniform in [1 − ``gain``, 1 + ``gain``].
It is applied to the resampled raw window, before smoothing and min–max scaling, only to training batches;
validation, test, prediction and streaming never see it. Draws are seeded by the batch's windows, so a run (and
a resumed run) is reproducible.

The per-window min–max scaling of the paper's pipeline removes any positive gain of a channel, so ``gain``
changes only what heads with ``window_scale`` read; a rotation mixes the axes and survives the scaling.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class AugmentSettings(BaseModel):
    """Random sensor-frame rotation and gains of training windows (all zero: off, the paper's pipeline)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rotate_deg: float = Field(default=0.0, ge=0, le=180, description="largest rotation of the sensor frame, degrees"
                              " (random axis, angle uniform up to this), acc and gyro together")
    gain: float = Field(default=0.0, ge=0, lt=1, description="acc and gyro each scaled by a factor uniform in"
                        " [1 - gain, 1 + gain] per window")

    @property
    def active(self) -> bool:
        return self.rotate_deg > 0 or self.gain > 0


def rotations(n: int, max_deg: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` rotation matrices (Rodrigues): uniformly random axes, angles uniform in [0, ``max_deg``]."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.radians(rng.uniform(0.0, max_deg, size=n))
    k = np.zeros((n, 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k -= k.transpose(0, 2, 1)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def augment_windows(windows: np.ndarray, settings: AugmentSettings, rng: np.random.Generator) -> np.ndarray:
    """Raw windows ``(B, length, 6)`` (acc xyz, gyro xyz) seen through a randomly turned, re-gained sensor."""
    if windows.shape[-1] != 6:
        raise ValueError(f"sensor-frame augmentation needs the 6 IMU channels (acc xyz, gyro xyz), got {windows.shape[-1]}")
    b = windows.shape[0]
    out = windows.astype(np.float32, copy=True)
    if settings.rotate_deg > 0:  # acc and gyro as 2·length row vectors per window, times Rᵀ: one batched matmul
        r = rotations(b, settings.rotate_deg, rng).astype(np.float32)
        out = (out.reshape(b, -1, 3) @ r.transpose(0, 2, 1)).reshape(windows.shape)
    if settings.gain > 0:
        g = rng.uniform(1 - settings.gain, 1 + settings.gain, size=(b, 1, 2)).astype(np.float32)
        out[..., :3] *= g[..., :1]
        out[..., 3:] *= g[..., 1:]
    return out


def batch_rng(seed: int, windows: np.ndarray) -> np.random.Generator:
    """The draws of one batch: a function of the run's seed and the batch's windows (so replaying an epoch, as a
    resumed run does, replays its augmentation)."""
    w = np.asarray(windows, dtype=np.int64)
    return np.random.default_rng([seed & 0xFFFFFFFF, w.size, *(int(v) for v in w[:4])])
