"""int8 and fp16 exports: calibrated on the checkpoint's own training data, their accuracy change on its test split
measured and stored, run by the streaming predictor unchanged; bad requests are one line."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")

from exotask.deploy.export import export_model  # noqa: E402
from exotask.errors import ConfigError  # noqa: E402
from exotask.stream import StreamPredictor  # noqa: E402


@pytest.mark.parametrize("precision", ["int8", "fp16"])
def test_a_quantized_export_records_its_accuracy_change_and_streams(exported, tmp_path, precision):
    ckpt, fp32_path, fp32_meta = exported
    out = tmp_path / f"{precision}.onnx"
    meta = export_model(ckpt, out, quantize=precision)
    record = meta["precision"]
    assert record["precision"] == precision and fp32_meta["precision"] == {"precision": "fp32"}
    assert set(record["change"]) == {"gait_phase/rmse", "terrain/balanced_accuracy"} and record["test_windows"] > 0
    for key, change in record["change"].items():
        assert change == pytest.approx(record["quantized"][key] - record["fp32"][key])
    if precision == "int8":
        assert record["format"] in ("QDQ", "QOperator") and record["calibration_windows"] > 0
        assert record["format"] in record["candidates"]
    assert fp32_path.stat().st_size == pytest.approx(record["fp32_costs"]["file_bytes"], rel=0.01)
    assert out.stat().st_size < 0.8 * fp32_path.stat().st_size
    # the streaming predictor runs it as it is, close to the fp32 model
    ours, theirs = StreamPredictor(out), StreamPredictor(fp32_path)
    rng = np.random.default_rng(1)
    window = rng.normal(0, 1, (4, ours.window, 6)).astype(np.float32)
    window[..., 2] += 9.81
    phase, reference = ours.predict_windows(window)[0], theirs.predict_windows(window)[0]
    d = np.abs(phase - reference)
    assert np.isfinite(phase).all() and np.minimum(d, 100 - d).max() < 10
    last = None
    for x in window[0]:
        last = ours.update(x)
    assert last is not None and np.isfinite(last["gait_phase"])


def test_bad_quantize_requests_are_one_line(exported, tmp_path):
    ckpt = exported[0]
    with pytest.raises(ConfigError, match="--quantize must be int8 or fp16, got 'int4'"):
        export_model(ckpt, tmp_path / "a.onnx", quantize="int4")
    with pytest.raises(ConfigError, match="at its rate \\(50 Hz\\): export at that rate, not 100 Hz"):
        export_model(ckpt, tmp_path / "b.onnx", rate=100.0, quantize="int8")
    assert not list(tmp_path.iterdir())


def test_missing_calibration_data_is_one_line_and_nothing_is_written(exported, tmp_path):
    import shutil

    from exotask.errors import CheckpointError
    from exotask.model.checkpoint import annotate_checkpoint

    ckpt = tmp_path / "moved.ckpt"
    shutil.copyfile(exported[0], ckpt)
    annotate_checkpoint(ckpt, data={"kind": "path", "path": str(tmp_path / "gone"), "format": "csv", "options": {},
                                    "recordings": 3, "rates": [50.0]})
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(CheckpointError, match="quantizing needs the checkpoint's training data to calibrate on, and it"
                                              " cannot be read \\(data folder .*gone does not exist\\)"):
        export_model(ckpt, out / "model.onnx", quantize="int8")
    assert not list(out.iterdir())
    if importlib.util.find_spec("litert_torch") is not None:  # a full-integer LiteRT model calibrates the same way
        with pytest.raises(CheckpointError, match="quantizing needs the checkpoint's training data"):
            export_model(ckpt, out / "model.tflite", quantize="int8")
        assert not list(out.iterdir())
