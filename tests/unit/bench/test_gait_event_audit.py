"""The gait-event bench's audit (bench/bench_gait_events.py): an annotated swing the foot spends still is flagged,
its missed events are listed with the detection the signal does show, and leaving its recording out changes only
that person's figures."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
from bench_gait_events import MISS_KINDS, missed, missed_rows, person_counts, still_swings, swing_stillness  # noqa: E402
from gait_events_data import Foot  # noqa: E402

from exotask.gait.foot_imu import detect  # noqa: E402
from exotask.recordings.gaps import GapReport  # noqa: E402
from tests.signals import synthetic_foot  # noqa: E402

RATE = 100.0


def _foot(trial: str, seed: int, shift_step: int | None = None) -> tuple[Foot, object]:
    acc, gyro, fo, fs = synthetic_foot(RATE, seed=seed)
    events = np.round(np.stack([fo, fs], axis=1)).astype(np.int64)
    if shift_step is not None:  # annotate one swing 0.45 s late: inside the still stance that follows it
        events[shift_step] += int(0.45 * RATE)
    n = acc.shape[0]
    gaps = GapReport(first=0, lost=0, gaps=0, long_gaps=0, filled=np.zeros(n, bool), too_long=np.zeros(n, bool), repeated=0)
    foot = Foot(trial, "right", RATE, acc, gyro, 0, gaps, events, (0, n - 1), (n, n))
    return foot, detect(acc, gyro, RATE)


def _resampled(foot: Foot):
    from scipy.signal import resample_poly

    return resample_poly(foot.acc, 1, 2, axis=0), resample_poly(foot.gyro, 1, 2, axis=0)


def test_a_swing_annotated_in_a_still_stance_is_flagged_and_its_misses_listed():
    clean, ev_clean = _foot("1-1", seed=0)
    shifted, ev_shifted = _foot("2-1", seed=1, shift_step=5)
    assert np.nanmax(swing_stillness(clean, ev_clean)) < 0.5
    share = swing_stillness(shifted, ev_shifted)
    assert share[5] > 0.5 and np.nanmax(np.delete(share, 5)) < 0.5

    swings = still_swings([clean, shifted], [ev_clean, ev_shifted])
    assert [(f.trial, j) for f, j, _ in swings] == [("2-1", 5)]

    lost = missed(shifted, ev_shifted, 0.15)
    assert [m["event"] for m in lost] == ["foot_off", "foot_strike"]
    for m in lost:
        assert -470 <= m["nearest_ms"] <= -430  # the step the signal shows, 0.45 s before the annotation
        assert m["kind"] == MISS_KINDS[0] and m["still"] > 50
    assert len(missed_rows(shifted, ev_shifted, 0.15)) == 2 and missed(clean, ev_clean, 0.15) == []
    # at half the rate the same swing and the same misses
    half = detect(*_resampled(shifted), RATE / 2)
    assert swing_stillness(shifted, half, factor=2)[5] > 0.5
    assert [m["kind"] for m in missed(shifted, half, 0.15, factor=2)] == [MISS_KINDS[0]] * 2

    every = person_counts([clean, shifted], 1, 0.15, [ev_clean, ev_shifted])
    kept = person_counts([clean, shifted], 1, 0.15, [ev_clean, ev_shifted], skip=frozenset({id(shifted)}))
    assert every["2"][:2] == [2, 2] and "2" not in kept  # two missed, two false; the recording left out
    assert every["1"] == kept["1"] and every["1"][:2] == [0, 0]


def test_a_step_under_the_peak_floor_that_turns_is_told_from_one_that_barely_moves():
    foot, ev = _foot("3-1", seed=2)
    a, b = (foot.events[3] - foot.first).astype(int)
    across = np.cross(ev.axis, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)  # an axis the sagittal rate does not see
    pad = int(0.2 * RATE)
    for peak, kind in ((4.0 * ev.peak_floor, MISS_KINDS[2]), (0.95 * ev.peak_floor, MISS_KINDS[3])):
        gyro = foot.gyro.copy()
        gyro[a - pad : b + pad + 1] = 0.0  # this step's swing, push-off and landing taken out ...
        gyro[a : b + 1] = np.outer(np.hanning(b - a + 1), across) * peak  # ... and a turn about another axis put in
        turned = Foot(foot.trial, foot.side, RATE, foot.acc, gyro, 0, foot.gaps, foot.events, foot.walk, foot.uturn)
        lost = missed(turned, detect(foot.acc, gyro, RATE), 0.15)
        assert [m["kind"] for m in lost] == [kind, kind]
        assert all(m["sagittal"] < m["floor"] for m in lost)
