"""Mounting correction: rotate a recording's IMU so that its gravity lies along one axis.

A thigh IMU strapped on a little tilted sees gravity, and the leg's rotation, mixed into other channels than
the model was trained on. ``gravity_rotation`` finds the smallest rotation (Rodrigues' formula) that takes
the recording's mean gravity direction onto ``target`` (by default −x: HuGaDB's nominal thigh mounting, whose
accelerometer reads −1 g on x); the heading about gravity is left as mounted. Gravity is the mean
acceleration of the still samples (angular rate below ``still_gyro`` rad/s) when there is at least a second of
them, else of the whole recording (linear accelerations average out over a walk). It uses the whole
recording, so online use needs a short calibration (standing, a few steps) first.
"""

from __future__ import annotations

import numpy as np

TARGET = np.array([-1.0, 0.0, 0.0])


def mean_gravity(imu: np.ndarray, rate: float, valid: np.ndarray | None = None, still_gyro: float = 0.5) -> np.ndarray:
    """Unit vector of the mean gravity reading of an ``(n, 6)`` IMU (acc m/s², gyro rad/s)."""
    acc, gyro = np.asarray(imu[:, :3], dtype=np.float64), np.asarray(imu[:, 3:], dtype=np.float64)
    use = np.ones(acc.shape[0], dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    still = use & (np.linalg.norm(gyro, axis=1) < still_gyro)
    m = acc[still].mean(axis=0) if still.sum() >= rate else acc[use].mean(axis=0) if use.any() else acc.mean(axis=0)
    norm = np.linalg.norm(m)
    return m / norm if norm > 0 else TARGET.copy()


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation matrix taking unit vector ``a`` onto unit vector ``b``."""
    v, c = np.cross(a, b), float(np.dot(a, b))
    if c < -1 + 1e-9:  # opposite: half a turn about any axis perpendicular to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1 + c)


def gravity_rotation(imu: np.ndarray, rate: float, valid: np.ndarray | None = None,
                     target: np.ndarray = TARGET) -> np.ndarray:
    return rotation_between(mean_gravity(imu, rate, valid), np.asarray(target, dtype=np.float64))


def rotate(imu: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Both sensors of an ``(n, 6)`` IMU expressed in the rotated frame."""
    out = np.empty_like(imu)
    out[:, :3] = imu[:, :3] @ r.T
    out[:, 3:] = imu[:, 3:] @ r.T
    return out
