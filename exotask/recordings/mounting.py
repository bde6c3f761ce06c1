"""How each person's input sensor sits: gravity in the sensor's frame in a known posture, and the angular-rate
scale while walking, against the other people of the same recording set.

A sensor strapped on turned (or a gyroscope with another gain) makes one person's windows unlike everyone
else's. Gravity seen by a still sensor in a known posture (standing: the thigh is near vertical for everyone)
gives the sensor's orientation relative to the leg up to a rotation about gravity; a person whose direction lies
far from the others' (``limit_deg``) is flagged. Samples of other postures say little: sitting turns a thigh by
about 90°, stairs flex it, so a recording's mean acceleration follows its activities as much as its mounting.
Gravity cannot show a sensor turned about the vertical: the thigh's swing can. The first principal axis of the
angular rate inside gait cycles (the flexion axis, in the sensor's frame) against the people's median axis
(``axis_deg``) shows that turn, and the rate's spread along it against the people's median (``rate_ratio``) a
gyroscope gain or a sensor on another segment.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .recording import GRAVITY, Recording

STILL_GYRO = 0.3  # rad/s: a still sensor turns slower than this
STILL_ACC = 1.0  # m/s²: and its acceleration norm lies this close to 1 g
MIN_SAMPLES = 20


@dataclass(frozen=True)
class Mounting:
    """One person's estimate (None where their recordings hold no such samples)."""

    subject: str
    posture_samples: int
    gravity: tuple[float, float, float] | None  # unit vector in the sensor frame
    angle_deg: float | None  # from the people's median direction
    rate_spread: float | None  # rad/s, inside gait cycles
    rate_ratio: float | None  # over the people's median
    flags: tuple[str, ...]
    swing_axis: tuple[float, float, float] | None = None  # unit flexion axis in the sensor frame
    axis_deg: float | None = None  # from the people's median axis

    def record(self) -> dict:
        return {"subject": self.subject, "posture_samples": self.posture_samples,
                "gravity": None if self.gravity is None else [round(v, 4) for v in self.gravity],
                "angle_deg": None if self.angle_deg is None else round(self.angle_deg, 1),
                "rate_spread": None if self.rate_spread is None else round(self.rate_spread, 3),
                "rate_ratio": None if self.rate_ratio is None else round(self.rate_ratio, 2),
                "swing_axis": None if self.swing_axis is None else [round(v, 4) for v in self.swing_axis],
                "axis_deg": None if self.axis_deg is None else round(self.axis_deg, 1), "flags": list(self.flags)}


def parse_posture(text: str) -> tuple[str, str]:
    """``"activity=standing"`` → ``("activity", "standing")``."""
    label, sep, value = text.partition("=")
    if not sep or not label.strip() or not value.strip():
        raise ValueError(f"posture must be LABEL=VALUE (e.g. activity=standing), got {text!r}")
    return label.strip(), value.strip()


def still(imu: np.ndarray) -> np.ndarray:
    """Samples where the (acc, gyro) sensor is still: slow rotation and an acceleration norm near 1 g."""
    return (np.linalg.norm(imu[:, 3:], axis=1) < STILL_GYRO) & (np.abs(np.linalg.norm(imu[:, :3], axis=1) - GRAVITY) < STILL_ACC)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(float(_unit(u) @ _unit(v)), -1.0, 1.0))))


def _median_direction(vectors: list[np.ndarray]) -> np.ndarray | None:
    """A robust mean direction: the normalised mean of the half of the unit vectors nearest the plain mean (an
    outlier must not pull the reference it is measured against)."""
    if len(vectors) < 3:
        return None
    mean = _unit(np.sum(vectors, axis=0))
    near = sorted(vectors, key=lambda g: _angle(g, mean))[: max(len(vectors) // 2 + 1, 3)]
    return _unit(np.sum(near, axis=0))


def mounting(recordings: Sequence[Recording], posture: tuple[str, str], gait: dict[str, np.ndarray] | None = None,
             limit_deg: float = 20.0, rate_range: tuple[float, float] = (0.5, 2.0),
             axis_limit_deg: float = 35.0) -> list[Mounting]:
    """Per subject: gravity in the input sensor's frame over the still samples labelled ``posture`` (label,
    value), its angle from the median direction of all subjects; inside gait cycles (``gait``: recording id →
    bool mask of samples in labelled cycles) the angular rate's first principal axis against the subjects'
    median axis, and its spread over the subjects' median. Flags a subject whose gravity angle exceeds
    ``limit_deg``, whose swing axis lies beyond ``axis_limit_deg`` or whose rate ratio leaves ``rate_range``."""
    label, value = posture
    sums: dict[str, np.ndarray] = {}
    counts: dict[str, int] = {}
    moving: dict[str, list[np.ndarray]] = {}
    for rec in recordings:
        imu = rec.imu.astype(np.float64)
        ok = np.ones(rec.n_samples, dtype=bool) if rec.input_valid is None else rec.input_valid
        labels = rec.labels.get(label)
        if labels is not None:
            m = (labels == value) & still(imu) & ok
            sums[rec.subject] = sums.get(rec.subject, np.zeros(3)) + imu[m, :3].sum(axis=0)
            counts[rec.subject] = counts.get(rec.subject, 0) + int(m.sum())
        if gait is not None and rec.recording_id in gait:  # walking: in gait cycles, not in the still posture
            walking = gait[rec.recording_id] & ok & (labels != value if labels is not None else True)
            moving.setdefault(rec.subject, []).append(imu[walking, 3:])
    subjects = sorted({r.subject for r in recordings})
    gravity = {s: _unit(sums[s]) for s in subjects if counts.get(s, 0) >= MIN_SAMPLES}
    spread, axes = {}, {}
    for s, parts in moving.items():
        rate = np.concatenate(parts)
        if rate.shape[0] >= MIN_SAMPLES:
            centred = rate - rate.mean(axis=0)
            _, sv, vt = np.linalg.svd(centred, full_matrices=False)
            spread[s] = float(sv[0] / np.sqrt(centred.shape[0]))
            axes[s] = vt[0]
    if axes:  # an axis has no sign: orient every one like the first (_median_direction then needs no sign)
        ref = next(iter(axes.values()))
        axes = {s: a if a @ ref >= 0 else -a for s, a in axes.items()}
    median_dir = _median_direction(list(gravity.values()))
    median_axis = _median_direction(list(axes.values()))
    median_spread = float(np.median(list(spread.values()))) if len(spread) >= 3 else None
    out = []
    for s in subjects:
        g = gravity.get(s)
        angle = _angle(g, median_dir) if g is not None and median_dir is not None else None
        ratio = spread[s] / median_spread if s in spread and median_spread else None
        axis_deg = _angle(axes[s], median_axis) if s in axes and median_axis is not None else None
        flags = []
        if angle is not None and angle > limit_deg:
            flags.append(f"gravity {angle:.0f}° from the others' while {label}={value} (limit {limit_deg:g}°):"
                         " the sensor sits turned")
        if axis_deg is not None and axis_deg > axis_limit_deg:
            flags.append(f"swing axis {axis_deg:.0f}° from the others' while walking (limit {axis_limit_deg:g}°):"
                         " the sensor sits turned about the leg")
        if ratio is not None and not rate_range[0] <= ratio <= rate_range[1]:
            flags.append(f"angular rate {ratio:.1f}× the others' while walking: another gyroscope gain or segment")
        out.append(Mounting(s, counts.get(s, 0), None if g is None else tuple(float(v) for v in g), angle,
                            spread.get(s), ratio, tuple(flags),
                            None if s not in axes else tuple(float(v) for v in axes[s]), axis_deg))
    return out
