"""The input pipeline: causal windows ending at their sample, resampled to 200 records, smoothed, min–max scaled,
and the window scale (each channel's minimum and maximum before scaling) that heads may read."""

import numpy as np
import pytest

from exotask.data.pipeline import PipelineSettings, build_inputs, build_windows, minmax, resample_windows, smooth


def ramp_signal(n=400, channels=6):
    # channel c holds (c + 1) * sample index: a window's content tells exactly which samples it came from
    return (np.arange(n)[:, None] * (np.arange(channels) + 1)[None, :]).astype(np.float32)


def test_window_ends_exactly_at_the_labelled_sample_and_has_200_records():
    sig = ramp_signal()
    spans = PipelineSettings().source_samples(50.0)
    ends = np.array([200, 250, 399])
    w = resample_windows(sig, ends, np.full(3, spans[0]), 200)
    assert w.shape == (3, 200, 6)
    np.testing.assert_allclose(w[:, -1, 0], ends)  # last record = the end sample itself (causal)
    np.testing.assert_allclose(w[:, 0, 0], ends - spans[0] + 1)  # first record = T seconds back
    assert np.all(np.diff(w[:, :, 0], axis=1) > 0)


def test_three_window_lengths_span_their_seconds():
    s = PipelineSettings()
    assert s.window_seconds == [1.5, 1.6, 1.7]
    spans = s.source_samples(50.0)
    np.testing.assert_array_equal(spans, [75, 80, 85])
    np.testing.assert_array_equal(s.source_samples(100.0), [150, 160, 170])
    assert s.first_end(50.0) == 84  # the first sample every copy can end at
    sig = ramp_signal()
    w = resample_windows(sig, np.full(3, 300), spans, 200)
    np.testing.assert_allclose(w[:, 0, 0], 300 - spans + 1)


def test_minmax_scales_each_window_channel_to_unit_range():
    rng = np.random.default_rng(0)
    w = rng.normal(size=(5, 200, 6)).astype(np.float32) * 30 + 7
    out = minmax(w)
    np.testing.assert_allclose(out.min(axis=1), 0, atol=1e-6)
    np.testing.assert_allclose(out.max(axis=1), 1, atol=1e-6)


def test_constant_channel_gives_zeros_not_nan():
    sig = ramp_signal()
    sig[:, 2] = 9.81  # a dead / constant channel
    x = build_windows(sig, np.array([150, 399]), np.array([80, 80]), PipelineSettings())
    assert x.shape == (2, 6, 200) and x.dtype == np.float32
    assert np.isfinite(x).all()
    assert np.all(x[:, 2, :] == 0)
    assert np.allclose(x[:, [0, 1, 3, 4, 5]].max(axis=2), 1)


def test_smoothing_width_one_leaves_resampled_values():
    sig = np.random.default_rng(1).normal(size=(300, 6)).astype(np.float32)
    raw = resample_windows(sig, np.array([299]), np.array([200]), 200)
    x = build_windows(sig, np.array([299]), np.array([200]), PipelineSettings(smoothing=1))
    lo, hi = raw.min(axis=1, keepdims=True), raw.max(axis=1, keepdims=True)
    np.testing.assert_allclose(x.transpose(0, 2, 1), (raw - lo) / (hi - lo), atol=1e-6)


def test_settings_reject_nonpositive_window():
    with pytest.raises(ValueError, match="window length"):
        PipelineSettings(window_seconds=[1.5, 0])


def test_window_scale_is_each_channels_min_and_max_before_scaling(recordings):
    rec, settings = recordings[0], PipelineSettings()
    ends = np.array([200, 321, rec.n_samples - 1])
    spans = np.full(3, 80)
    x, scale = build_inputs(rec.imu, ends, spans, settings)
    smoothed = smooth(resample_windows(rec.imu.astype(np.float32), ends, spans, settings.length), settings.smoothing)
    np.testing.assert_allclose(scale[:, :6], smoothed.min(axis=1), rtol=1e-6)
    np.testing.assert_allclose(scale[:, 6:], smoothed.max(axis=1), rtol=1e-6)
    np.testing.assert_array_equal(x, build_windows(rec.imu, ends, spans, settings))
    # the scaled window is blind to an offset and a gain of a channel; the scale is not
    shifted = rec.imu.copy()
    shifted[:, 0] = 3.0 * shifted[:, 0] + 5.0
    x2, scale2 = build_inputs(shifted, ends, spans, settings)
    np.testing.assert_allclose(x2, x, atol=1e-5)
    np.testing.assert_allclose(scale2[:, 0], 3.0 * scale[:, 0] + 5.0, rtol=1e-5)


def test_a_window_decimated_4_fold_is_low_passed_first_and_the_export_matrix_does_the_same():
    from exotask.data.pipeline import PipelineSettings, antialias_width, linear_map, resample_windows, smooth

    settings = PipelineSettings()
    assert antialias_width(80, 200) == antialias_width(320, 200) == 1 and antialias_width(800, 200) == 5
    n = 800
    t = np.arange(2000)
    tone = np.cos(np.pi * t * 0.5)[:, None].repeat(6, axis=1)  # at a quarter of the sensor's rate: aliases at 4:1
    plain = resample_windows(tone, np.array([1500]), np.array([80]), 200)  # no decimation: untouched
    np.testing.assert_allclose(plain[0, -1], tone[1500])
    decimated = resample_windows(tone, np.array([1500]), np.array([n]), 200)
    # without the box the records would hold the tone at full amplitude; the edges average fewer samples
    assert np.abs(decimated[0, 3:-3]).max() < 0.25 and np.abs(decimated).max() < 0.34
    window = tone[1500 - n + 1 : 1501]
    np.testing.assert_allclose(linear_map(n, settings) @ window, smooth(decimated, settings.smoothing)[0], atol=1e-9)
