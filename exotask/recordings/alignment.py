"""The rotation between two recording sets' sensor frames (``exotask data inspect NEW --against MODEL``).

Two directions fix a thigh sensor's orientation on the leg, and both can be read from recordings without labels:

- **gravity**: the mean acceleration direction while the sensor is still (stretches of ``STILL_S`` with no
  turning: standing), else over the samples of walking (the thigh's mean orientation in gait, a few degrees
  from vertical); a set's estimate uses the same kind as the set it is compared with;
- **the swing axis**: the first principal axis of the angular rate while the thigh turns (> ``MOVING_RATE``),
  the flexion/extension axis. Its sign is fixed by the gait's asymmetry: a thigh flexes fast in swing and extends
  slowly through stance, so the rate along the flexion axis is skewed to the positive side.

:func:`rotation_between` finds the rotation ``R`` (model = R · new) that best maps the new set's two directions
onto the model's (the least-squares rotation of Wahba's problem, by SVD, gravity weighted above the axis), so the
axis map to pass is ``-o axes=`` :func:`~exotask.recordings.frame.axes_text` ``(R)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DataError
from .frame import axes_text, rotation_angle, still_samples
from .recording import Recording

MOVING_RATE = 1.0  # rad/s
MIN_SAMPLES = 50
#: below this angle two frames agree (the people of one data set differ by about this much)
AGREE_DEG = 10.0


@dataclass(frozen=True)
class FrameSignature:
    """A recording set's gravity directions (while still, and over walking) and swing axis, unit vectors in its
    sensor frame; ``gravity_still`` is None when it holds too few still samples."""

    gravity_walking: tuple[float, float, float]
    swing_axis: tuple[float, float, float]
    gravity_still: tuple[float, float, float] | None = None

    def record(self) -> dict[str, Any]:
        return {k: None if v is None else [round(float(x), 6) for x in v] for k, v in
                (("gravity_walking", self.gravity_walking), ("swing_axis", self.swing_axis),
                 ("gravity_still", self.gravity_still))}

    @classmethod
    def of_record(cls, record: dict[str, Any]) -> FrameSignature:
        still = record.get("gravity_still")
        return cls(tuple(record["gravity_walking"]), tuple(record["swing_axis"]), None if still is None else tuple(still))


def _unit(v: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(x) for x in v / np.linalg.norm(v))


def signature(recordings: Sequence[Recording]) -> FrameSignature:
    """The :class:`FrameSignature` of a set's thigh IMU (faulty samples left out)."""
    acc, gyro, still = [], [], []
    for r in recordings:
        ok = r.input_valid if r.input_valid is not None else np.ones(r.n_samples, dtype=bool)
        acc.append(r.imu[ok, :3].astype(np.float64))
        gyro.append(r.imu[ok, 3:].astype(np.float64))
        still.append(still_samples(r.imu[ok], r.rate))
    acc, gyro, still = np.concatenate(acc), np.concatenate(gyro), np.concatenate(still)
    moving = np.linalg.norm(gyro, axis=1) > MOVING_RATE
    if moving.sum() < MIN_SAMPLES:
        raise DataError(f"{recordings[0].source if recordings else 'recordings'}: fewer than {MIN_SAMPLES} samples"
                        " of a turning thigh: the frame needs recordings of walking")
    g = gyro[moving]
    _, _, vt = np.linalg.svd(g - g.mean(axis=0), full_matrices=False)
    axis = vt[0]
    along = g @ axis
    skew = float(np.mean((along - along.mean()) ** 3))
    axis = axis if skew >= 0 else -axis
    gravity_still = _unit(acc[still].mean(axis=0)) if still.sum() >= MIN_SAMPLES else None
    return FrameSignature(_unit(acc[moving].mean(axis=0)), _unit(axis), gravity_still)


def rotation_between(new: FrameSignature, model: FrameSignature) -> np.ndarray:
    """The rotation ``R`` with model ≈ R · new for both directions (gravity while still when both sets have it)."""
    if new.gravity_still is not None and model.gravity_still is not None:
        g_new, g_model = new.gravity_still, model.gravity_still
    else:
        g_new, g_model = new.gravity_walking, model.gravity_walking
    pairs = [(np.array(g_model), np.array(g_new), 2.0), (np.array(model.swing_axis), np.array(new.swing_axis), 1.0)]
    b = sum(w * np.outer(m, n) for m, n, w in pairs)
    u, _, vt = np.linalg.svd(b)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def _rotations() -> list[np.ndarray]:
    """The 24 signed permutation matrices that are rotations (an IMU's axes turned in steps of 90°)."""
    import itertools

    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            m[np.arange(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    return out


#: the 24 turns of an IMU's axes in steps of 90° (signed permutation matrices with determinant 1)
AXIS_TURNS = _rotations()


@dataclass(frozen=True)
class FrameMatch:
    """How a new set's frame relates to a model's: the estimated rotation, the nearest turn of the axes in steps of
    90° (what ``-o axes=`` takes), and what remains after it (the spread of mounting between people, about
    10–20° in HuGaDB and the synthetic set)."""

    rotation: np.ndarray
    turn: np.ndarray

    @property
    def angle_deg(self) -> float:
        return rotation_angle(self.rotation)

    @property
    def residual_deg(self) -> float:
        return rotation_angle(self.turn.T @ self.rotation)

    @property
    def agree(self) -> bool:
        return bool(np.allclose(self.turn, np.eye(3)))

    def record(self) -> dict[str, Any]:
        return {"agree": self.agree, "angle_deg": round(self.angle_deg, 1), "axes": axes_text(self.turn),
                "residual_deg": round(self.residual_deg, 1), "matrix": axes_text(self.rotation, tol_deg=0.0)}


def match_frames(new: FrameSignature, model: FrameSignature) -> FrameMatch:
    """The rotation from ``new``'s frame to ``model``'s and the turn of the axes nearest to it."""
    r = rotation_between(new, model)
    turn = max(AXIS_TURNS, key=lambda m: float(np.trace(m.T @ r)))
    return FrameMatch(r, turn)
