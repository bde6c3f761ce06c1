"""Bad input on the robot's side is one clear error or a counted drop, never a crash of the control loop (the
streaming rows of docs/reliability.md)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")
from exotask.stream import StreamError, StreamPredictor  # noqa: E402


@pytest.fixture(scope="module")
def predictor(exported):
    return StreamPredictor(exported[1])


def test_a_sample_of_the_wrong_shape_is_one_error(predictor):
    for bad in (np.ones(5), np.ones((3, 7)), np.ones((2, 3, 6)), []):
        with pytest.raises(StreamError, match="a sample must have 6 values"):
            predictor.update(bad)
    with pytest.raises(StreamError, match="one time stamp"):
        predictor.update(np.ones((4, 6)), t=[0.0, 0.02])


def test_any_numeric_dtype_is_read_and_text_is_one_error(predictor):
    predictor.reset()
    for dtype in (np.float64, np.int16, np.float16):
        predictor.update(np.ones(6, dtype=dtype))
    with pytest.raises(StreamError, match="a sample must be 6 numbers"):
        predictor.update(np.array(["a"] * 6))
    with pytest.raises(StreamError, match="a sample must be 6 numbers"):
        predictor.update({"acc": 1})


def test_a_nan_burst_is_held_flagged_and_recovered_from(predictor, exported):
    predictor.reset()
    n = predictor.window
    rng = np.random.default_rng(0)
    clean = rng.normal(0, 1, (3 * n, 6)).astype(np.float32)
    clean[:, 2] += 9.81
    burst = clean.copy()
    burst[n + 5 : n + 25] = np.nan
    outs = [predictor.update(x) for x in burst]
    flags = [o["window_ok"] for o in outs[n - 1 :]]
    assert all(np.isfinite(o["gait_phase"]) for o in outs[n - 1 :])
    assert not all(flags) and flags[-1]  # flagged while the burst is in the window, clean after


def test_time_going_backwards_is_a_counted_drop(predictor):
    predictor.reset()
    for i in range(predictor.window + 5):
        predictor.update(np.ones(6), t=i / predictor.rate)
    last = predictor.update(np.ones(6), t=0.0)
    assert predictor.counts["dropped"] == 1 and last is not None


def test_a_file_that_is_not_an_export_and_a_truncated_model_are_one_line(exported, tmp_path):
    not_onnx = tmp_path / "notes.onnx"
    not_onnx.write_text("hello")
    with pytest.raises(StreamError, match="not an ONNX model"):
        StreamPredictor(not_onnx)
    truncated = tmp_path / "cut.onnx"
    data = exported[1].read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(StreamError, match="not an ONNX model"):
        StreamPredictor(truncated)
    with pytest.raises(StreamError, match="does not exist"):
        StreamPredictor(tmp_path / "missing.onnx")
