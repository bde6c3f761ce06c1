"""The baselines as exotask estimator plugins: found through the entry points, fit on training people only,
causal, and accurate on signals of known phase (a periodic angle; synthetic walks of people they never saw)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from exotask_baselines import AdaptiveOscillator, FootStrikeTimer, circular_mean, stride_seconds

from exotask.api import (
    ContactSettings,
    DataError,
    PhaseEstimator,
    Recording,
    SynthSettings,
    estimator_violations,
    generate,
    phase_labels,
    recording_cycles,
)
from exotask.contracts.registry import discover_estimators


def labels(rec) -> np.ndarray:
    ph, ok = phase_labels(rec.n_samples, recording_cycles(rec, ContactSettings()))
    return np.where(ok, ph, np.nan)


def rmse(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Circular RMSE (% of the cycle) where both are defined, and the share of b's samples that a covers."""
    ok = np.isfinite(a) & np.isfinite(b)
    d = np.abs(a[ok] - b[ok])
    return float(np.sqrt(np.mean(np.minimum(d, 100 - d) ** 2))), float(ok.sum() / np.isfinite(b).sum())


def test_registered_under_exotask_estimators_and_honouring_the_contract():
    reg = discover_estimators()
    assert {"adaptive_oscillator", "strike_timer_foot", "strike_timer_thigh"} <= set(reg.entries)
    for name in ("adaptive_oscillator", "strike_timer_foot", "strike_timer_thigh"):
        assert estimator_violations(reg.plugin_class(name), name) == []

    class Bad(AdaptiveOscillator):
        name = "bad"
        needs = ("emg",)

    assert estimator_violations(Bad, "bad") == ["needs emg, not among imu, foot_imu, contact"]
    assert issubclass(FootStrikeTimer, PhaseEstimator)


def periodic(f: float, seconds: float, rate: float, start: float) -> tuple[Recording, np.ndarray]:
    """A thigh whose sagittal angle (about z) is a two-harmonic periodic curve at f Hz, and its true phase."""
    t = np.arange(int(seconds * rate)) / rate
    phase = 2 * math.pi * f * t + start
    rate_z = 2 * math.pi * f * (0.5 * np.cos(phase) + 0.3 * np.cos(2 * phase + 1.0))  # d/dt of the angle
    imu = np.zeros((t.size, 6), dtype=np.float32)
    imu[:, 1] = 9.81
    imu[:, 5] = rate_z
    truth = np.mod(phase / (2 * math.pi) * 100, 100)
    return Recording(rate=rate, imu=imu, subject="P", recording_id=f"p{f}"), truth


def test_the_adaptive_oscillator_locks_on_a_periodic_angle_and_its_frequency():
    slow, slow_truth = periodic(0.7, 40, 100.0, 0.0)
    fast, fast_truth = periodic(1.1, 40, 100.0, 1.0)
    test, test_truth = periodic(0.8, 40, 100.0, 2.0)  # another frequency, another start: only the offset carries
    ao = AdaptiveOscillator()
    ao.fit([slow, fast], [slow_truth, fast_truth])
    assert ao.fitted.f_lo < 0.7 and ao.fitted.f_hi > 1.1  # the training people's stride frequencies, with a margin
    estimate = ao.run(test)
    assert np.isnan(estimate[: int(ao.options.warmup_s * 100)]).all()  # the warm-up is not scored as a phase
    late = np.arange(test.n_samples) > 20 * 100  # after the oscillator has locked on
    error, _ = rmse(np.where(late, estimate, np.nan), test_truth)
    assert error < 3.0
    assert abs(ao.omega / (2 * math.pi) - 0.8) < 0.02


@pytest.fixture(scope="module")
def walks():
    recs = generate(SynthSettings(subjects=3, contact="foot_imu", seconds=30))
    return recs, [labels(r) for r in recs]


@pytest.mark.parametrize("name, bound", [("strike_timer_foot", 4.0), ("strike_timer_thigh", 6.0),
                                         ("adaptive_oscillator", 10.0)])
def test_each_estimator_on_walks_of_people_it_never_saw(walks, name, bound):
    """Leave one person out on the synthetic set (three terrains, three cadences each): every person's pooled
    RMSE under the bound, and every labelled sample but the warm-ups scored."""
    recs, truth = walks
    reg = discover_estimators()
    for person in sorted({r.subject for r in recs}):
        train = [i for i, r in enumerate(recs) if r.subject != person]
        est = reg.build(name, {}, "test")
        est.fit([recs[i] for i in train], [truth[i] for i in train])
        mine = [i for i, r in enumerate(recs) if r.subject == person]
        estimate = np.concatenate([est.run(recs[i]) for i in mine])
        error, covered = rmse(estimate, np.concatenate([truth[i] for i in mine]))
        assert error < bound and covered > 0.7, (person, error, covered)


def test_the_estimate_is_causal(walks):
    recs, truth = walks
    est = FootStrikeTimer()
    est.fit(recs[1:], truth[1:])
    whole = est.run(recs[0])
    cut = 900
    head = Recording(rate=recs[0].rate, imu=recs[0].imu[:cut], subject="S", recording_id="cut",
                     foot_imu=recs[0].foot_imu[:cut])
    np.testing.assert_array_equal(est.run(head), whole[:cut])  # no sample after the cut changed one before it


def test_a_stream_the_recording_lacks_is_one_line():
    rec = Recording(rate=50.0, imu=np.zeros((100, 6), np.float32), subject="S", recording_id="r", source="r.csv")
    with pytest.raises(DataError, match="r.csv: estimator strike_timer_foot needs foot_imu"):
        FootStrikeTimer().run(rec)


def test_circular_mean_wraps():
    assert circular_mean(np.array([98.0, 2.0])) == pytest.approx(0.0, abs=1e-9) or \
        circular_mean(np.array([98.0, 2.0])) == pytest.approx(100.0, abs=1e-9)
    assert circular_mean(np.array([10.0, 20.0])) == pytest.approx(15.0)


def test_the_oscillator_holds_while_the_thigh_is_still_and_picks_up_the_gait_again():
    train, train_truth = periodic(0.9, 40, 100.0, 0.0)
    ao = AdaptiveOscillator()
    ao.fit([train], [train_truth])
    walk, truth = periodic(0.9, 60, 100.0, 0.5)
    imu = walk.imu.copy()
    imu[2000:3500, 3:] = 0.0  # 15 s standing still in the middle of the walk
    paused = Recording(rate=100.0, imu=imu, subject="P", recording_id="paused")
    estimate = ao.run(paused)
    assert np.isnan(estimate[2400:3500]).all()  # no phase while still (once the last second's motion has faded)
    assert abs(ao.omega / (2 * math.pi) - 0.9) < 0.03  # the frequency was not unlearned over the pause
    after = np.arange(walk.n_samples) > 3500 + 100 * ao.options.rewarm_s
    error, covered = rmse(np.where(after, estimate, np.nan), np.where(after, truth, np.nan))
    assert error < 5.0 and covered > 0.95


def test_the_strike_timer_fits_which_sign_of_the_rate_is_the_swing(walks):
    """The same walks with the foot sensor mounted the other way round (the sagittal rate's sign flipped): the fit
    finds the swing on the other side of the axis, and the estimate is as good."""
    recs, truth = walks
    flipped = [Recording(rate=r.rate, imu=r.imu, subject=r.subject, recording_id=r.recording_id,
                         foot_imu=r.foot_imu * np.array([1, 1, 1, -1, -1, -1], np.float32)) for r in recs]
    errors = []
    for data in (recs, flipped):
        est = FootStrikeTimer()
        est.fit(data[1:], truth[1:])
        errors.append(rmse(est.run(data[0]), truth[0])[0])
    assert errors[1] == pytest.approx(errors[0], abs=0.5) and errors[0] < 4.0


def test_stride_seconds_counts_whole_labelled_cycles_only():
    phase = np.tile(np.arange(0, 100, 10.0), 4)  # four cycles of 10 samples
    phase[25] = np.nan  # the third cycle is broken: not a whole cycle
    assert stride_seconds(phase, 10.0).tolist() == [1.0]
