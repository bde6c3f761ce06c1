"""The gait-event bench's audit (bench/bench_gait_events.py): an annotated swing the foot spends still is flagged,
its missed events are listed with the detection the signal does show, a step under the peak floor is told turning
from barely moving, and leaving a recording out changes only that person's figures."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import resample_poly

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
from bench_gait_events import (  # noqa: E402
    MISS_KINDS,
    foot_key,
    missed,
    missed_rows,
    person_counts,
    still_swings,
    swing_stillness,
)
from gait_events_data import Foot  # noqa: E402

from exotask.gait.foot_imu import detect  # noqa: E402
from exotask.recordings.gaps import GapReport  # noqa: E402
from tests.signals import synthetic_foot  # noqa: E402

RATE = 100.0
SHIFT_S = 0.45  # one swing annotated this late: inside the still stance that follows it


def _foot(trial: str, seed: int, shift_step: int | None = None, uturn: tuple[int, int] | None = None) -> Foot:
    acc, gyro, fo, fs = synthetic_foot(RATE, seed=seed)
    events = np.round(np.stack([fo, fs], axis=1)).astype(np.int64)
    if shift_step is not None:
        events[shift_step] += int(SHIFT_S * RATE)
    n = acc.shape[0]
    gaps = GapReport(first=0, lost=0, gaps=0, long_gaps=0, filled=np.zeros(n, bool), too_long=np.zeros(n, bool), repeated=0)
    return Foot(trial, "right", RATE, acc, gyro, 0, gaps, events, (0, n - 1), uturn or (n, n))


def _half_rate(foot: Foot):
    return detect(resample_poly(foot.acc, 1, 2, axis=0), resample_poly(foot.gyro, 1, 2, axis=0), RATE / 2)


def test_a_swing_annotated_in_a_still_stance_is_flagged_and_its_misses_listed():
    clean, shifted = _foot("1-1", seed=0), _foot("2-1", seed=1, shift_step=5)
    ev_clean, ev_shifted = detect(clean.acc, clean.gyro, RATE), detect(shifted.acc, shifted.gyro, RATE)
    assert np.nanmax(swing_stillness(clean, ev_clean)) < 0.5
    share = swing_stillness(shifted, ev_shifted)
    assert share[5] > 0.5 and np.nanmax(np.delete(share, 5)) < 0.5
    assert [(f.trial, j) for f, j, _ in still_swings([clean, shifted], [ev_clean, ev_shifted])] == [("2-1", 5)]

    swing_ms = 1000 * (shifted.events[5, 1] - shifted.events[5, 0]) / RATE
    for factor, ev in ((1, ev_shifted), (2, _half_rate(shifted))):
        lost = missed(shifted, ev, 0.15, factor)
        assert [m["event"] for m in lost] == ["foot_off", "foot_strike"]
        for m in lost:
            # the step the signal shows, 0.45 s before the annotation (one sample of either rate)
            assert abs(m["nearest_ms"] + 1000 * SHIFT_S) <= 1000 * factor / RATE + 1
            assert abs(m["swing_ms"] - swing_ms) <= 1000 * factor / RATE
            assert m["kind"] == MISS_KINDS[0] and m["still"] > 50
    assert len(missed_rows(missed(shifted, ev_shifted, 0.15))) == 2 and missed(clean, ev_clean, 0.15) == []

    every = person_counts([clean, shifted], 1, 0.15, [ev_clean, ev_shifted])
    kept = person_counts([clean, shifted], 1, 0.15, [ev_clean, ev_shifted], skip=frozenset({foot_key(shifted)}))
    assert every["2"][:2] == [2, 2] and "2" not in kept  # two missed, two false; the recording left out
    assert every["1"] == kept["1"] and every["1"][:2] == [0, 0]


def test_a_still_swing_inside_the_u_turn_is_not_scored():
    n = _foot("2-1", seed=1).acc.shape[0]
    probe = _foot("2-1", seed=1, shift_step=5)
    lo, hi = int(probe.events[5, 0]) - 40, int(probe.events[5, 1]) + 40  # the U-turn around the shifted swing
    inside = _foot("2-1", seed=1, shift_step=5, uturn=(lo, hi))
    assert hi < n
    ev = detect(inside.acc, inside.gyro, RATE)
    assert still_swings([inside], [ev]) == []
    assert all(m["kind"] != MISS_KINDS[0] for m in missed(inside, ev, 0.15))


@pytest.mark.parametrize("peak, kind", [(4.0, MISS_KINDS[2]), (1.5, MISS_KINDS[3]), (0.95, MISS_KINDS[3])])
def test_a_step_under_the_peak_floor_that_turns_is_told_from_one_that_barely_moves(peak, kind):
    """One step's swing replaced by a hump about an axis the sagittal rate does not see, ``peak`` × the recording's
    mid-swing peak floor: it turns from twice the floor up, below that it barely moves."""
    foot = _foot("3-1", seed=2)
    ev = detect(foot.acc, foot.gyro, RATE)
    a, b = (foot.events[3] - foot.first).astype(int)
    across = np.cross(ev.axis, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    pad = int(0.2 * RATE)
    gyro = foot.gyro.copy()
    gyro[a - pad : b + pad + 1] = 0.0  # this step's swing, push-off and landing taken out ...
    gyro[a : b + 1] = np.outer(np.hanning(b - a + 1), across) * peak * ev.peak_floor  # ... a turn put in
    turned = Foot(foot.trial, foot.side, RATE, foot.acc, gyro, 0, foot.gaps, foot.events, foot.walk, foot.uturn)
    lost = missed(turned, detect(foot.acc, gyro, RATE), 0.15)
    assert [m["kind"] for m in lost] == [kind, kind]
    assert all(m["sagittal"] < m["floor"] and m["still"] < 50 for m in lost)
