"""Foot contact from FSR or a contact channel: hysteresis, debouncing, gait events and the paper's phase labels."""

import numpy as np
import pytest

from exotask.gait.contact import (
    ContactSettings,
    contact_events,
    contact_from_fsr,
    debounce,
    gait_cycles,
    hysteresis,
    phase_labels,
    recording_cycles,
)
from exotask.recordings.synth import SynthSettings, generate_with_truth


def test_hysteresis_holds_state_between_thresholds():
    s = np.array([0, 0.15, 0.3, 0.15, 0.12, 0.05, 0.15, 0.3])
    np.testing.assert_array_equal(hysteresis(s, on=0.2, off=0.1), [0, 0, 1, 1, 1, 0, 0, 1])


def test_debounce_removes_short_blips_and_gaps():
    c = np.array([0] * 10 + [1] * 2 + [0] * 10 + [1] * 20 + [0] * 1 + [1] * 10 + [0] * 10, dtype=bool)
    out = debounce(c, rate=50, min_stance_s=0.1, min_swing_s=0.1)  # 5 samples minimum
    flp, fsp = contact_events(out)
    np.testing.assert_array_equal(fsp, [22])  # the 2-sample blip is gone
    np.testing.assert_array_equal(flp, [53])  # the 1-sample lift-off is gone


def test_events_and_phase_labels_on_a_known_contact_pattern():
    # FLP (first sample off the ground) at 10, 110; FSP (first sample on the ground) at 50
    c = np.zeros(200, dtype=int)
    c[:10] = 1
    c[50:110] = 1
    flp, fsp = contact_events(c)
    np.testing.assert_array_equal(flp, [10, 110])
    np.testing.assert_array_equal(fsp, [50])
    cycles = gait_cycles(flp, fsp, rate=50)
    assert len(cycles) == 1
    phase, valid = phase_labels(200, cycles, fsp_percent=40)
    assert phase[10] == 0 and valid[10]  # FLP → 0 %
    assert phase[50] == pytest.approx(40)  # FSP → 40 %
    assert phase[30] == pytest.approx(20)  # halfway through swing
    assert phase[80] == pytest.approx(70)  # halfway through stance
    assert phase[109] == pytest.approx(40 + 60 * 59 / 60)
    assert not valid[:10].any() and not valid[110:].any()  # outside complete cycles: masked, not guessed
    assert valid[10:110].all()


def test_long_pause_is_not_labelled():
    flp, fsp = np.array([0, 50, 400]), np.array([20, 70])
    cycles = gait_cycles(flp, fsp, rate=50, max_cycle_s=3.0)  # 50→400 is 7 s
    np.testing.assert_array_equal(cycles.start, [0])


def test_fsr_events_match_the_generators_true_events():
    s = SynthSettings(subjects=2, seconds=10, seed=7)
    for rec, truth in generate_with_truth(s):
        cycles = recording_cycles(rec, ContactSettings())
        true_flp = np.ceil(truth.flp_times * rec.rate).astype(int)
        true_fsp = np.ceil(truth.fsp_times * rec.rate).astype(int)
        assert len(cycles) >= len(true_flp) - 2  # every complete cycle found
        for found, true in ((cycles.start, true_flp), (cycles.strike, true_fsp)):
            err = np.abs(found[:, None] - true[None, :]).min(axis=1)
            assert err.max() <= 1, rec.recording_id  # within one sample (20 ms)


def test_fsr_with_no_variation_has_no_contact():
    assert not contact_from_fsr(np.full((100, 2), 5.0), rate=50).any()


def test_another_definition_of_the_events_moves_them_and_the_labels():
    rec, _ = generate_with_truth(SynthSettings(subjects=1, seconds=10, seed=3))[0]
    ours = recording_cycles(rec, ContactSettings())
    theirs = recording_cycles(rec, ContactSettings(foot_off_shift_s=0.04, foot_strike_shift_s=0.1))
    off, k = int(round(0.04 * rec.rate)), int(round(0.1 * rec.rate))
    common = np.intersect1d(ours.start + off, theirs.start)
    assert common.size >= len(ours) - 2  # the same cycles, each foot-off 0.04 s later
    i, j = np.searchsorted(ours.start + off, common), np.searchsorted(theirs.start, common)
    np.testing.assert_array_equal(theirs.strike[j], ours.strike[i] + k)  # each strike 0.1 s later
    # the labels lag: at a sample where ours says 40 % (the strike), theirs is still in the swing
    ph_ours, _ = phase_labels(rec.n_samples, ours)
    ph_theirs, ok = phase_labels(rec.n_samples, theirs)
    s = ours.strike[i[1]]
    assert ok[s] and ph_theirs[s] < ph_ours[s] == pytest.approx(40)
    with pytest.raises(ValueError):
        ContactSettings(foot_strike_shift_s=0.5)  # beyond any definition's distance


def test_foot_imu_contact_has_the_same_minimum_swing_as_a_switch(monkeypatch):
    """A heel's drop read as a swing of its own gives a lift-off of 85 ms between two strikes: no step. The
    foot-IMU path debounces as the FSR and contact paths do, so that stance stays one and its cycle is labelled
    from the first strike."""
    import exotask.gait.contact as contact_module
    from exotask.gait.foot_imu import FootEvents
    from exotask.recordings.recording import Recording

    rate, n = 100.0, 400
    fo, fs = np.array([50.0, 160.0, 250.0]), np.array([10.0, 100.0, 168.5, 300.0])  # 160 → 168.5: the heel's "swing"
    monkeypatch.setattr(contact_module, "detect", lambda *a, **k: FootEvents(fo, fs, np.zeros(n), np.zeros(3)))
    rec = Recording(rate=rate, imu=np.zeros((n, 6), np.float32), subject="s", recording_id="r",
                    foot_imu=np.zeros((n, 6), np.float32))
    on = contact_module.recording_contact(rec, ContactSettings())
    assert on[100:250].all() and not on[50:100].any()  # one stance, from the first strike to the next foot-off
    flp, fsp = contact_events(on)
    np.testing.assert_array_equal(flp, [50, 250])
    np.testing.assert_array_equal(fsp, [10, 100])  # the last strike has no foot-off after it: unknown
    raw = contact_module.recording_contact(rec, ContactSettings(min_swing_s=0.0))
    assert not raw[160:168].any()  # without the minimum, the 85-ms lift-off stays and splits the stance
