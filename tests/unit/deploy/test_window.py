"""The pipeline outside a graph (exotask.deploy.window): the banded resampling map is the dense one, exactly, and
gives training's windows; the decodings are the tasks' own."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from exotask.data.pipeline import MINMAX_EPS, PipelineSettings, build_inputs, linear_map
from exotask.deploy.window import banded, decode, dequantize, prepare, quantize, resample


@pytest.mark.parametrize("n", [80, 94, 160, 320, 800, 37])
def test_the_banded_map_is_the_dense_map_and_much_smaller(n):
    settings = PipelineSettings()
    dense = linear_map(n, settings)
    starts, weights = banded(dense)
    rebuilt = np.zeros_like(dense)
    for r, (s, w) in enumerate(zip(starts, weights)):
        rebuilt[r, s : s + weights.shape[1]] = w
    np.testing.assert_allclose(rebuilt, dense, rtol=0, atol=1e-7)  # float32 of the same weights, no more
    assert starts.min() >= 0 and starts.max() + weights.shape[1] <= n
    if n >= 320:
        assert weights.size * 8 < dense.size  # the point: 500 Hz needs 200 × 23, not 200 × 800


@pytest.mark.parametrize("n", [80, 94, 800])
def test_prepare_gives_trainings_windows_and_scale(n):
    settings = PipelineSettings()
    rng = np.random.default_rng(n)
    signal = (rng.normal(size=(n, 6)) * [3, 3, 3, 1, 1, 1] + [0, 9.8, 0, 0, 0, 0]).astype(np.float32)
    signal[:, 4] = 0.25  # a constant channel: zeros, never NaN
    x_ref, s_ref = build_inputs(signal, np.array([n - 1]), np.array([n]), settings)
    starts, weights = banded(linear_map(n, settings))
    x, s = prepare(signal, starts, weights, MINMAX_EPS)
    np.testing.assert_allclose(x, x_ref[0], atol=2e-6)
    np.testing.assert_allclose(s, s_ref[0], atol=2e-5)
    assert not x[4].any() and np.isfinite(x).all()
    assert resample(signal, starts, weights).shape == (6, settings.length)


def test_decodings_are_the_tasks_own():
    from exotask.contracts.registry import discover_tasks

    tasks = discover_tasks()
    raw = torch.randn(64, 2)
    phase = tasks.build("gait_phase", {}, "test")
    np.testing.assert_allclose(decode("angle", raw.numpy()), phase.export_decode(raw).numpy(), atol=1e-4)
    logits = torch.randn(64, 3)
    terrain = tasks.build("terrain", {}, "test")
    np.testing.assert_allclose(decode("softmax", logits.numpy()), terrain.export_decode(logits).numpy(), atol=1e-6)
    np.testing.assert_array_equal(decode("identity", logits.numpy()), logits.numpy())
    with pytest.raises(ValueError, match="known: identity, softmax, angle"):
        decode("atan", raw.numpy())


def test_quantize_saturates_and_round_trips_within_half_a_step():
    x = np.array([-10.0, -0.5, 0.0, 0.3, 0.5, 10.0], dtype=np.float32)
    q = quantize(x, 0.01, -5)
    assert q.dtype == np.int8 and q[0] == -128 and q[-1] == 127
    back = dequantize(q, 0.01, -5)
    assert np.abs(back[1:-1] - x[1:-1]).max() <= 0.005 + 1e-7
