"""The built-in synthetic set: deterministic for its seed, and physically plausible."""

from __future__ import annotations

import numpy as np

from exotask.gait.contact import ContactSettings, recording_cycles
from exotask.recordings.synth import SynthSettings, generate


def test_synthetic_set_is_deterministic_and_physical():
    s = SynthSettings(subjects=2, seconds=10, seed=11)
    a, b = generate(s), generate(s)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.imu, y.imu)
    assert not np.array_equal(generate(SynthSettings(subjects=2, seconds=10, seed=12))[0].imu, a[0].imu)
    assert len(a) == 2 * 3 * 4
    by_id = {r.recording_id: r for r in a}
    level, stairs = by_id["S01_level_walking_90"], by_id["S01_stair_ascent_90"]
    # gravity along the thigh when upright-ish: mean specific force ≈ 1 g
    assert 8.5 < np.linalg.norm(level.imu[:, :3], axis=1).mean() < 11
    # stair ascent swings the thigh through a larger angle: sagittal rate integrated over each cycle
    def rom(rec):
        c = recording_cycles(rec, ContactSettings())
        return np.median([np.ptp(np.cumsum(rec.imu[s:e, 5]) / rec.rate) for s, e in zip(c.start, c.end)])
    assert rom(stairs) > 1.3 * rom(level)
    assert 20 < np.degrees(rom(level)) < 50
    for rec in a:
        cyc = recording_cycles(rec, ContactSettings())
        stance = (cyc.end - cyc.strike) / (cyc.end - cyc.start)
        assert 0.55 < np.median(stance) < 0.7, rec.recording_id
        cadence = 120 * rec.rate / np.median(cyc.end - cyc.start)
        assert abs(cadence - float(rec.recording_id.rsplit("_", 1)[1])) < 5


def test_the_simulated_foot_imu_is_segmented_at_the_generators_own_events():
    from exotask.gait.foot_imu import detect
    from exotask.recordings.synth import generate_with_truth

    for rate in (50.0, 100.0):
        errors, missed, total, extra = [], 0, 0, 0
        for rec, truth in generate_with_truth(SynthSettings(subjects=2, seconds=10, rate=rate, contact="foot_imu")):
            assert rec.fsr is None and rec.foot_imu.shape == (rec.n_samples, 6)
            ev = detect(rec.foot_imu[:, :3], rec.foot_imu[:, 3:], rec.rate)
            for true, found in ((truth.flp_times, ev.foot_off / rate), (truth.fsp_times, ev.foot_strike / rate)):
                # events within a swing of the recording's ends have no whole swing to be found from
                inner = true[(true > 0.6) & (true < rec.duration - 0.6)]
                total += inner.size
                for t in inner:
                    gap = np.abs(found - t)
                    if found.size and gap.min() < 0.1:
                        errors.append(found[gap.argmin()] - t)
                    else:
                        missed += 1
                extra += int(sum(np.abs(true - f).min() > 0.1 for f in found)) if true.size else found.size
        errors = np.abs(np.array(errors))
        assert missed == 0 and extra <= 0.01 * total, (rate, missed, extra, total)
        assert np.median(errors) < 0.005 and errors.max() < 0.015, rate  # seconds: within a sample or so
