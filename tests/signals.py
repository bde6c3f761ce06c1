"""Foot-IMU signals with known gait events, built by construction: the detector's tests and the readers' tests
that need real-looking walks."""

from __future__ import annotations

import numpy as np

from exotask.gait.foot_imu import FootEventSettings


def synthetic_foot(rate: float, seed: int = 0, first_peak: float = 6.0):
    """A foot IMU walking at ~1.1 s strides with known events, in a random mounting orientation.

    The sagittal rate per stride: still stance (0) → push-off trough (−6 rad/s) → mid-swing peak (+6) →
    strike trough (−3) → still. Foot-off is where the rate recovers to ``fo_fraction`` of the push-off trough
    and foot-strike where it falls to ``fs_fraction`` of the strike trough: the events are known by
    construction. The first step (gait initiation) swings with ``first_peak``; the last one lands flat (no strike
    trough), so its foot-strike is where the rate falls to ``fs_end_fraction`` of the peak.
    """
    s = FootEventSettings()
    rng = np.random.default_rng(seed)
    fo_true, fs_true, knots_t, knots_v = [], [], [], []
    t = 0.5
    steps = 12
    for i in range(steps):
        stride = 1.1 * (1 + 0.03 * rng.standard_normal())
        peak = first_peak if i == 0 else 6.0
        trough = -min(6.0, 2 * peak)
        tr = t + 0.6 * stride  # push-off trough
        # rising line trough → +peak over 0.1 s: where it reaches fo_fraction × trough
        fo = tr + 0.1 * (1 - s.fo_fraction) * -trough / (peak - trough)
        pk, st = tr + 0.2, tr + 0.38
        if i < steps - 1:
            fs = st - 0.06 + 0.06 * s.fs_fraction  # falling line 0 → −3 over 0.06 s
            knots_t += [tr - 0.12, tr, tr + 0.1, pk, st - 0.06, st, st + 0.1]
            knots_v += [0, -6 if i else trough, peak, peak, 0, -3, 0]
        else:  # flat landing: peak → 0 over 0.06 s and still
            fs = st - 0.06 + 0.06 * (1 - s.fs_end_fraction)
            knots_t += [tr - 0.12, tr, tr + 0.1, st - 0.06, st, st + 0.1]
            knots_v += [0, trough, peak, peak, 0, 0]
        fo_true.append(fo), fs_true.append(fs)
        t += stride
    acc, gyro = mounted_foot(knots_t, knots_v, t + 0.5, rate, rng)
    return acc, gyro, np.array(fo_true) * rate, np.array(fs_true) * rate


def mounted_foot(knots_t: list[float], knots_v: list[float], seconds: float, rate: float, rng):
    """acc and gyro of a foot whose sagittal rate runs linearly through the knots, in a random mounting, with noise."""
    n = int(seconds * rate)
    w = np.interp(np.arange(n) / rate, knots_t, knots_v)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))  # random mounting
    gyro = np.stack([np.zeros(n), np.zeros(n), w], axis=1) @ q.T + rng.normal(0, 0.02, (n, 3))
    acc = np.tile(q @ np.array([0, 9.81, 0]), (n, 1)) + rng.normal(0, 0.05, (n, 3))
    return acc, gyro


def landing_foot(rate: float, landing: str, seed: int = 0, notch: float | None = None):
    """A foot IMU whose strides land ``toe`` first (stair descent) or swing with a ``notch``, with known strikes.

    ``toe``: push-off trough (−6 rad/s) → the swing's peak (+4.5) → a 40-ms dip at −0.3 where the toes land → the heel
    dropping onto the step (+6, taller than the swing) → still, no loading trough: foot-strike is at the dip.
    ``notch``: a swing with two humps (+6, a notch at +3.5, +5.5) that then falls through zero into the loading
    trough (−3) like any heel strike: foot-strike is where the rate crosses ``fs_fraction`` of that trough.
    ``humped``: ``toe`` with a swing of two humps (+4.5, a notch at +1.5, +3.5) before the toes land: three
    peaks, and the landing is the dip between the last two. ``notch`` (``humped`` only): the swing's dip between
    its humps held for 40 ms at this angular rate (rad/s) instead, as the landing's dip is (it stops the foot
    nearly as the toes do)."""
    s = FootEventSettings()
    rng = np.random.default_rng(seed)
    strikes, knots_t, knots_v, t = [], [], [], 0.5
    for _ in range(10):
        stride = 1.1 * (1 + 0.03 * rng.standard_normal())
        tr = t + 0.6 * stride  # push-off trough
        if landing == "toe":
            knots_t += [tr - 0.12, tr, tr + 0.1, tr + 0.24, tr + 0.28, tr + 0.38, tr + 0.5]
            knots_v += [0, -6, 4.5, -0.3, -0.3, 6, 0]
            strikes.append(tr + 0.26)
        elif landing == "humped":
            dip_t, dip_v = ([tr + 0.17], [1.5]) if notch is None else ([tr + 0.15, tr + 0.19], [notch, notch])
            knots_t += [tr - 0.12, tr, tr + 0.09, *dip_t, tr + 0.25, tr + 0.33, tr + 0.37, tr + 0.47, tr + 0.6]
            knots_v += [0, -6, 4.5, *dip_v, 3.5, -0.3, -0.3, 6, 0]
            strikes.append(tr + 0.35)
        else:
            st = tr + 0.38
            knots_t += [tr - 0.12, tr, tr + 0.1, tr + 0.18, tr + 0.26, st - 0.06, st, st + 0.1]
            knots_v += [0, -6, 6, 3.5, 5.5, 0, -3, 0]
            strikes.append(st - 0.06 + 0.06 * s.fs_fraction)
        t += stride
    acc, gyro = mounted_foot(knots_t, knots_v, t + 0.5, rate, rng)
    return acc, gyro, np.array(strikes) * rate
