"""Foot-off and foot-strike from a foot IMU, on signals whose events are known by construction, at 50 and 100 Hz."""

from __future__ import annotations

import numpy as np
import pytest

from exotask.gait.foot_imu import FootEventSettings, detect, half_maximum_crossings, stillness
from tests.signals import landing_foot, synthetic_foot


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_foot_imu_events_at_known_times_any_orientation(rate):
    acc, gyro, fo, fs = synthetic_foot(rate, seed=int(rate))
    ev = detect(acc, gyro, rate)
    assert ev.foot_off.size == fo.size and ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_off, fo, atol=0.02 * rate)  # within 20 ms
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)  # within 30 ms (the strike is low-passed)
    mirrored = detect(acc, -gyro, rate)  # the sign comes from the swing, not the mounting
    np.testing.assert_allclose(mirrored.foot_off, ev.foot_off)


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_gait_initiation_step_with_a_small_swing_is_found(rate):
    acc, gyro, fo, fs = synthetic_foot(rate, seed=3, first_peak=1.3)  # a hesitant first step
    ev = detect(acc, gyro, rate)
    assert ev.foot_off.size == fo.size and ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_off[0], fo[0], atol=0.03 * rate)
    np.testing.assert_allclose(ev.foot_strike[-1], fs[-1], atol=0.03 * rate)  # the flat last landing


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_toe_first_landing_strikes_at_the_dip_not_at_foot_flat(rate):
    acc, gyro, fs = landing_foot(rate, "toe", seed=int(rate))
    ev = detect(acc, gyro, rate)
    assert ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)  # within 30 ms of the dip
    off = detect(acc, gyro, rate, FootEventSettings(toe_prominence=0))  # the rule off: the heel drop's end
    assert off.foot_strike.size == fs.size and np.all(off.foot_strike - fs > 0.08 * rate)


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_toe_first_landing_after_a_two_humped_swing_strikes_at_the_landing_dip(rate):
    """Three peaks before the loading trough (the swing's two humps, the heel's drop): the landing is the dip
    that falls to the floor, between the last two, not the swing's notch between the first two."""
    acc, gyro, fs = landing_foot(rate, "humped", seed=int(rate) + 2)
    ev = detect(acc, gyro, rate)
    assert ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)
    off = detect(acc, gyro, rate, FootEventSettings(toe_prominence=0))
    assert np.all(off.foot_strike - fs > 0.08 * rate)


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_of_two_dips_that_both_qualify_the_landing_is_the_deeper(rate):
    """The swing's notch stops the foot for 40 ms (0 rad/s), under the toe rule's dip fraction too: both pairs of
    neighbouring peaks qualify, and the landing is the pair whose dip falls deeper (the toes' −0.3), not the
    first."""
    acc, gyro, fs = landing_foot(rate, "humped", seed=int(rate) + 3, notch=0.0)
    ev = detect(acc, gyro, rate)
    assert ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_a_notched_swing_is_not_a_toe_landing(rate):
    acc, gyro, fs = landing_foot(rate, "notch", seed=int(rate) + 1)
    ev = detect(acc, gyro, rate)
    assert ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)  # at the loading trough, as any heel strike
    np.testing.assert_allclose(ev.foot_strike, detect(acc, gyro, rate, FootEventSettings(toe_prominence=0)).foot_strike)


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_a_first_step_below_the_fixed_thresholds_is_found_relative_to_the_walk(rate):
    """A first step whose swing peaks at 0.8 rad/s (under min_peak and the 99th-percentile fraction) is missed by
    the fixed thresholds; the walk-edge rule finds it from the walk's own median peak and stride, and adds
    nothing else."""
    acc, gyro, fo, fs = synthetic_foot(rate, seed=5, first_peak=0.8)
    fixed = detect(acc, gyro, rate)
    assert fixed.foot_off.size == fo.size - 1
    edge = detect(acc, gyro, rate, FootEventSettings(edge_fraction=0.1))
    assert edge.foot_off.size == fo.size and edge.foot_strike.size == fs.size
    np.testing.assert_allclose(edge.foot_off, fo, atol=0.03 * rate)
    np.testing.assert_allclose(edge.foot_strike, fs, atol=0.03 * rate)


def _walk_then_turn(rate: float):
    """A walk, then 2.5 s in which the foot turns on the spot for 0.5 s (about an axis across the swing's) between
    two still stances: the walk's acc and gyro, the whole signal's, and the walk's events."""
    acc, gyro, fo, fs = synthetic_foot(rate, seed=7)
    across = np.cross(detect(acc, gyro, rate).axis, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    t = np.arange(int(2.5 * rate)) / rate
    turn = np.interp(t, [1.0, 1.25, 1.5], [0.0, 4.0, 0.0], left=0.0, right=0.0)
    rng = np.random.default_rng(1)
    acc2 = np.concatenate([acc, np.tile(acc[-10:].mean(axis=0), (t.size, 1)) + rng.normal(0, 0.05, (t.size, 3))])
    gyro2 = np.concatenate([gyro, turn[:, None] * across + rng.normal(0, 0.02, (t.size, 3))])
    return acc, gyro, acc2, gyro2, fo, fs


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_a_pivot_step_is_found_at_the_turns_half_maximum_only_when_asked(rate):
    """After the walk the foot turns on the spot: 0.5 s of rotation about an axis across the swing's, between two
    still stances, with no sagittal swing. The fixed rules see nothing there; the pivot rule (relative to the
    walk's own median swing peak) adds one foot-off and one foot-strike where the turn's rate rises to half its
    maximum and falls back from it (1.125 and 1.375 s into the 2.5 s after the walk), and changes nothing else."""
    acc, gyro, acc2, gyro2, fo, fs = _walk_then_turn(rate)
    walk = detect(acc, gyro, rate)
    start, stop = acc.shape[0] + 1.0 * rate, acc.shape[0] + 1.5 * rate
    fixed = detect(acc2, gyro2, rate)  # the appended turn moves the bias and the axis by a hair: 0.01 samples
    np.testing.assert_allclose(fixed.foot_off, walk.foot_off, atol=0.01)
    np.testing.assert_allclose(fixed.foot_strike, walk.foot_strike, atol=0.01)
    pivot = detect(acc2, gyro2, rate, FootEventSettings(pivot_fraction=0.3))
    assert pivot.foot_off.size == fo.size + 1 and pivot.foot_strike.size == fs.size + 1
    np.testing.assert_allclose(pivot.foot_off[:-1], walk.foot_off, atol=0.01)
    np.testing.assert_allclose(pivot.foot_strike[:-1], walk.foot_strike, atol=0.01)
    assert start <= pivot.foot_off[-1] < pivot.foot_strike[-1] <= stop
    half_up, half_down = acc.shape[0] + 1.125 * rate, acc.shape[0] + 1.375 * rate
    assert abs(pivot.foot_off[-1] - half_up) <= 0.01 * rate and abs(pivot.foot_strike[-1] - half_down) <= 0.01 * rate
    high = detect(acc2, gyro2, rate, FootEventSettings(pivot_fraction=0.9))  # 4 rad/s is under 0.9 × the 6-rad/s swings
    assert high.foot_off.size == fo.size and high.foot_strike.size == fs.size


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_the_pivot_rule_adds_nothing_to_a_foot_that_never_reads_still(rate):
    """The walk and the turn of the test above, read by an accelerometer at 1.3 g at rest (off by more than
    ``still_acc``): with no stillness edges to time it from, the pivot rule adds nothing (and does not fail), and
    the events are those of the fixed rules."""
    _, _, acc2, gyro2, fo, fs = _walk_then_turn(rate)
    shaky = 1.3 * acc2
    assert not stillness(shaky, gyro2 - np.median(gyro2, axis=0), rate, FootEventSettings()).any()
    fixed = detect(shaky, gyro2, rate)
    assert fixed.foot_off.size == fo.size and fixed.foot_strike.size == fs.size
    pivot = detect(shaky, gyro2, rate, FootEventSettings(pivot_fraction=0.3))
    np.testing.assert_array_equal(pivot.foot_off, fixed.foot_off)
    np.testing.assert_array_equal(pivot.foot_strike, fixed.foot_strike)
    still = detect(acc2, gyro2, rate, FootEventSettings(pivot_fraction=0.3))  # the same turn, read still: found
    assert still.foot_off.size == fo.size + 1


def test_the_half_maximum_crossings_are_interpolated_between_samples():
    """A pivot step's events: where the turn's rate first rises to half its maximum and last falls from it, between
    samples; a maximum on the stretch's first or last sample is its own crossing there."""
    x = np.array([0.0, 0.0, 1.0, 3.0, 4.0, 2.0, 1.0, 0.0])
    rise, fall = half_maximum_crossings(x, 0, x.size)  # half of 4 = 2: between 1 and 3 (2 → 3) and at 5 exactly
    assert rise == pytest.approx(2.5) and fall == pytest.approx(5.0)
    rise, fall = half_maximum_crossings(x, 2, 7)  # the same stretch seen from sample 2: absolute sample positions
    assert rise == pytest.approx(2.5) and fall == pytest.approx(5.0)
    edge = np.array([4.0, 3.0, 1.0, 0.0])
    rise, fall = half_maximum_crossings(edge, 0, edge.size)
    assert rise == 0.0 and fall == pytest.approx(1.5)
