"""The streaming predictor (numpy + onnxruntime): parity with exotask predict sample by sample, held non-finite samples,
causal smoothing, no torch."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from exotask.model.checkpoint import load_model
from exotask.stream import StreamError, StreamPredictor
from exotask.workflows.predict import predict_recording
from tests.helpers import PHASE_TOL, PROB_TOL, circular

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")


def test_streaming_equals_predict_on_a_whole_recording(exported, synthetic_set, tmp_path):
    ckpt, onnx_path, meta = exported
    loaded = load_model(ckpt)
    rec = synthetic_set[5]
    offline, has = predict_recording(loaded, rec, ["gait_phase", "terrain"])
    predictor = StreamPredictor(onnx_path)
    n = predictor.window
    for i, sample in enumerate(rec.imu):
        out = predictor.update(sample)
        if i < n - 1:
            assert out is None and not has[i]
            continue
        assert has[i] and out["window_ok"]
        assert circular(out["gait_phase"], offline["gait_phase"][i]) < PHASE_TOL
        assert out["terrain"] == offline["terrain"][i]
        for c, p in out["terrain_p"].items():
            assert abs(p - offline[f"terrain_p_{c}"][i]) < PROB_TOL
    # a block of samples answers for its newest one; reset starts over
    predictor.reset()
    assert predictor.update(rec.imu[: n - 1]) is None
    out = predictor.update(rec.imu[n - 1 : n + 9])
    assert circular(out["gait_phase"], offline["gait_phase"][n + 8]) < PHASE_TOL


def test_a_non_finite_sample_is_held_and_flagged_not_propagated(exported, synthetic_set):
    _, onnx_path, _ = exported
    predictor = StreamPredictor(onnx_path)
    n = predictor.window
    imu = synthetic_set[0].imu[: 3 * n].copy()
    imu[n + 5, 2] = np.nan
    imu[n + 6] = np.inf
    flags = []
    for sample in imu:
        out = predictor.update(sample)
        if out is not None:
            assert np.isfinite(out["gait_phase"]) and all(np.isfinite(list(out["terrain_p"].values())))
            flags.append(out["window_ok"])
    flags = np.array(flags)  # outputs start at sample n-1
    bad = np.flatnonzero(~flags) + n - 1
    assert bad[0] == n + 5 and bad[-1] == n + 6 + n - 1  # flagged while a repaired sample is in the window
    assert flags[-1]


def test_streaming_needs_neither_torch_nor_lightning(exported):
    _, onnx_path, _ = exported
    code = ("import sys, numpy as np; from exotask.stream import StreamPredictor; import exotask.live;"
            f" p = StreamPredictor({str(onnx_path)!r}); [p.update(np.ones(6)) for _ in range(200)];"
            " bad = [m for m in ('torch', 'lightning', 'torchmetrics', 'pydantic') if m in sys.modules];"
            " assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_terrain_smoothing_is_causal_and_the_same_in_streaming_and_predict(exported, synthetic_set):
    from exotask.stream import ProbabilitySmoother
    from exotask.workflows.predict import smooth_probabilities

    p = np.random.default_rng(0).dirichlet(np.ones(3), size=200)
    q = p.copy()
    q[120:] = np.roll(q[120:], 1, axis=1)  # a different future
    a, b = smooth_probabilities(p, 0.5, 50.0), smooth_probabilities(q, 0.5, 50.0)
    np.testing.assert_array_equal(a[:120], b[:120])  # nothing before sample 120 saw what came after it
    assert not np.allclose(a[120:], b[120:])
    np.testing.assert_allclose(smooth_probabilities(p, 0.0, 50.0), p)
    alpha = ProbabilitySmoother(0.5, 50.0, 3).alpha
    np.testing.assert_allclose(a[1], p[0] + alpha * (p[1] - p[0]))
    ckpt, onnx_path, _ = exported
    rec = synthetic_set[11]
    offline, _ = predict_recording(load_model(ckpt), rec, ["terrain"], smoothing={"terrain": 0.4})
    predictor = StreamPredictor(onnx_path, smoothing={"terrain": 0.4})
    for i, sample in enumerate(rec.imu):
        out = predictor.update(sample)
        if out is not None:
            assert out["terrain"] == offline["terrain"][i]
            assert all(abs(v - offline[f"terrain_p_{c}"][i]) < PROB_TOL for c, v in out["terrain_p"].items())
    with pytest.raises(StreamError, match="not a classification task"):
        StreamPredictor(onnx_path, smoothing={"gait_phase": 0.5})
