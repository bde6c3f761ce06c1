"""Each swing's rise and travel from a foot-mounted IMU: strapdown integration between still stances.

Between two still stances (the SHOE test of :func:`exotask.gait.foot_imu.stillness`), the foot's orientation
is integrated from the gyroscope, starting from the tilt that gravity gives in the stance before the swing (the
heading is arbitrary and does not matter); each acceleration is turned into that level frame and gravity (the
stance's own reading of it) removed, and the velocity is integrated with the zero-velocity update: the foot is
still at both stances, so whatever velocity the integration has at the swing's end is drift, removed linearly
over the swing (Foxlin 2005, "Pedestrian tracking with shoe-mounted inertial sensors", IEEE CG&A; Skog et al.
2010). The swing's **rise** is the vertical displacement (up positive), its **travel** the horizontal one. No
gyroscope bias is removed (a still foot's slow roll is motion, not a bias to estimate from the stances).

On stairs the foot rises or falls by about two steps' height per swing (0.2–0.4 m) over a shorter travel than a
level stride's (about half of it): the terrain a recording's labels claim can be checked against what the foot
did (``bench/bench_hugadb_labels.py``, docs/data-hugadb.md). The estimate is a check, not a survey: at 58.8 Hz
and with the tilt taken from one stance, HuGaDB's level strides rise about +0.1 m (median) and one person's foot
more than another's, against about +0.26 m on its labelled ascents (the bench's report has the figures); compare
a stride with the same person's strides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .foot_imu import FootEventSettings, stillness


@dataclass(frozen=True)
class Swings:
    """The swings of one foot: ``start`` (first moving sample), ``stop`` (first still sample after it), and the
    foot's ``rise`` and ``travel`` over the swing, in metres; arrays of one length, in time order."""

    start: np.ndarray
    stop: np.ndarray
    rise: np.ndarray
    travel: np.ndarray

    def __len__(self) -> int:
        return int(self.start.size)


def swing_displacements(acc: np.ndarray, gyro: np.ndarray, rate: float, settings: FootEventSettings | None = None,
                        min_swing_s: float = 0.3, max_swing_s: float = 2.0, stance_s: float = 0.1) -> Swings:
    """The rise and travel of every swing of a foot IMU (``acc`` in m/s², ``gyro`` in rad/s, ``(n, 3)`` each,
    any mounting). A swing is a moving stretch between two still ones lasting ``min_swing_s``–``max_swing_s``
    (shorter: a shuffle; longer: not one step); gravity and the starting tilt come from the last ``stance_s`` of
    the stance before it."""
    acc, gyro = np.asarray(acc, dtype=np.float64), np.asarray(gyro, dtype=np.float64)
    if acc.shape != gyro.shape or acc.ndim != 2 or acc.shape[1] != 3:
        raise ValueError(f"acc and gyro must both be (n, 3), got {acc.shape} and {gyro.shape}")
    s = settings or FootEventSettings()
    still = stillness(acc, gyro, rate, s)
    step = np.diff(still.astype(np.int8))
    starts, stops = np.flatnonzero(step == -1) + 1, np.flatnonzero(step == 1) + 1
    rows: list[tuple[int, int, float, float]] = []
    before = max(int(round(stance_s * rate)), 1)
    for a in starts:
        k = int(np.searchsorted(stops, a, side="right"))  # stops[k]: this swing's end; stops[k - 1]: the last one's
        if k == stops.size:
            break
        b = int(stops[k])
        if not min_swing_s * rate <= b - a <= max_swing_s * rate:
            continue
        stance = acc[max(a - before, int(stops[k - 1]) if k else 0) : a]  # this stance's samples only
        rise, travel = _integrate(acc, gyro, rate, int(a), b, stance.mean(axis=0))
        rows.append((int(a), b, rise, travel))
    cols = list(zip(*rows)) if rows else [(), (), (), ()]
    return Swings(np.array(cols[0], dtype=np.int64), np.array(cols[1], dtype=np.int64),
                  np.array(cols[2], dtype=np.float64), np.array(cols[3], dtype=np.float64))


def _integrate(acc: np.ndarray, gyro: np.ndarray, rate: float, a: int, b: int, gravity: np.ndarray
               ) -> tuple[float, float]:
    """Rise and travel of the swing ``[a, b)`` (``a`` ≥ 1 its first moving sample, ``b`` the first still one), the
    stance's mean acceleration ``gravity`` giving the tilt at ``a - 1`` and the gravity removed."""
    g = float(np.linalg.norm(gravity))
    turn = level_rotation(gravity)  # sensor → level frame, at the stance's last sample
    velocity = np.zeros((b - a + 2, 3))  # from the stance's last sample (still: zero) to b
    for k, i in enumerate(range(a, b + 1), start=1):  # the rate between two samples: their mean (trapezoid)
        turn = turn * Rotation.from_rotvec((gyro[i - 1] + gyro[i]) / (2 * rate))
        velocity[k] = velocity[k - 1] + (turn.apply(acc[i]) - [0.0, 0.0, g]) / rate
    velocity -= np.linspace(0.0, 1.0, len(velocity))[:, None] * velocity[-1]  # still again at b: the rest is drift
    moved = velocity.sum(axis=0) / rate
    return float(moved[2]), float(np.hypot(moved[0], moved[1]))


def level_rotation(gravity: np.ndarray) -> Rotation:
    """The smallest rotation taking the direction of ``gravity`` (a still sensor's acceleration, up in its frame)
    to +z: the sensor's tilt, heading left as it is."""
    up = np.asarray(gravity, dtype=np.float64) / np.linalg.norm(gravity)
    axis = np.cross(up, [0.0, 0.0, 1.0])
    sin, cos = float(np.linalg.norm(axis)), float(up[2])
    if sin < 1e-12:  # already level, or upside down: half a turn about x
        return Rotation.identity() if cos > 0 else Rotation.from_rotvec([np.pi, 0.0, 0.0])
    return Rotation.from_rotvec(axis / sin * np.arctan2(sin, cos))
