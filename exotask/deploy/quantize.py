"""Smaller exported models: int8 through onnxruntime's static quantization, fp16 by converting the weights, each
with its accuracy change on the checkpoint's own test split measured and stored (``exotask export --quantize``).

- **int8**: activations and weights in int8, calibrated on windows drawn from the checkpoint's own training data
  (``CALIBRATION_WINDOWS`` windows at random ends, seeded). Both of onnxruntime's formats are made, QDQ
  (quantize/dequantize pairs around float operators) and QOperator (integer operators), and the more accurate on
  the test split is kept (smaller gait-phase RMSE change, then smaller terrain change); the metadata says which.
  The input pipeline's first product and min-max scaling stay in float (``nodes_to_exclude``): quantising raw m/s²
  and rad/s before the window's own scaling would spend the 8 bits on each channel's offset. Weights use 7 bits
  (``reduce_range``): without it, x86 CPUs lacking VNNI saturate, and the getting-started model lost 1.38 points
  of gait-phase RMSE instead of 0.06.
- **fp16**: weights and activations in float16, input and outputs kept float32 (``keep_io_types``), so a
  ``StreamPredictor`` feeds it unchanged.

The test split is the one the checkpoint records for its fit (``meta["split"]``) on its own data; every window of
it ending there (the deployed window length) is scored by both models: gait-phase RMSE in % of the cycle
(circular) and balanced accuracy of each classification task, against the labels.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import CheckpointError, ConfigError
from ..model.checkpoint import LoadedModel

log = logging.getLogger(__name__)

CALIBRATION_WINDOWS = 256
#: the precisions ``exotask export --quantize`` makes
PRECISIONS = ("int8", "fp16")
#: test windows scored per model (every one of the split when it has fewer)
TEST_WINDOWS = 4000


def _window_set(loaded: LoadedModel):
    """The window set of the checkpoint's fit: its own recordings (its data description: synthetic settings, or its
    folder read with its reader and options, then its subject filters) and tasks."""
    from ..contracts.reader import read_data
    from ..data.windowset import WindowSet
    from ..recordings.recording import of_subjects
    from ..recordings.synth import SynthSettings, generate

    desc = loaded.meta["data"]
    try:
        if desc["kind"] == "synthetic":
            recordings = generate(SynthSettings(**desc["synth"]))
        else:
            recordings, _ = read_data(desc["path"], desc.get("format"), desc.get("options") or {},
                                      source="checkpoint data options")
    except Exception as exc:  # noqa: BLE001 - the data may be gone: one line saying so
        raise CheckpointError(f"{loaded.path}: quantizing needs the checkpoint's training data to calibrate on, and it"
                              f" cannot be read ({str(exc).splitlines()[0]})") from None
    recordings = of_subjects(recordings, desc.get("subjects"), desc.get("exclude_subjects"))
    return WindowSet(recordings, dict(loaded.module.tasks), loaded.pipeline)


def raw_windows(windows, ends: np.ndarray, n: int) -> np.ndarray:
    """The last ``n`` raw samples up to each window end ``(k, n, 6)`` (window ends index ``windows.ends``)."""
    idx = windows.ends[ends][:, None] + np.arange(-n + 1, 1)[None, :]
    return windows.signal[idx]


def calibration_and_test(loaded: LoadedModel, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Calibration windows (from the fit's training ends), test windows (its test ends) and their labels."""
    from ..data.specs import parse_split

    windows = _window_set(loaded)
    first = windows.offsets[windows.end_recording]
    usable = np.flatnonzero(windows.ends - first >= n - 1)  # ends with n raw samples of their recording behind
    split, _ = parse_split(loaded.meta["split"], str(loaded.path)).make(windows)
    rng = np.random.default_rng(seed)
    train = np.intersect1d(split.train, usable)
    calibration = raw_windows(windows, rng.choice(train, size=min(CALIBRATION_WINDOWS, train.size), replace=False), n)
    test = np.intersect1d(split.test, usable)
    if test.size > TEST_WINDOWS:
        test = np.sort(rng.choice(test, size=TEST_WINDOWS, replace=False))
    truth = {}
    for name, task in loaded.module.tasks.items():
        ends = windows.ends[test]
        valid = windows.valid[name][ends]
        decoded = np.asarray(task.decode_target(torch.from_numpy(windows.targets[name][ends])))
        classes = task.class_names()
        if classes is not None:  # class names → their index in the model's outputs
            index = {c: i for i, c in enumerate(classes)}
            truth[name] = np.where(valid, [index.get(str(c), -1) for c in decoded], -1)
        else:
            truth[name] = np.where(valid, decoded.reshape(len(ends), -1)[:, 0].astype(float), np.nan)
    return calibration.astype(np.float32), raw_windows(windows, test, n).astype(np.float32), truth


def score(path: Path, windows: np.ndarray, truth: dict[str, np.ndarray], tasks: dict[str, Any]) -> dict[str, float]:
    """:func:`metrics` of the ONNX model at ``path`` on ``windows``."""
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    names = list(tasks)
    return metrics(dict(zip(names, session.run(names, {"imu": windows}))), truth, tasks)


def metrics(outs: dict[str, np.ndarray], truth: dict[str, np.ndarray], tasks: dict[str, Any]) -> dict[str, float]:
    """Gait-phase-like regression RMSE (circular, % of the cycle) and balanced accuracy of each classification task
    of decoded outputs ``outs`` (one array per task, a row per window) against ``truth``."""
    result = {}
    for name, task in tasks.items():
        classes = task.class_names()
        true = truth[name]
        if classes is None:
            ok = np.isfinite(true)
            d = np.abs(outs[name].reshape(len(true), -1)[:, 0][ok] - true[ok])
            result[f"{name}/rmse"] = float(np.sqrt(np.mean(np.minimum(d, 100 - d) ** 2)))
        else:
            ok = true >= 0
            pred = outs[name].argmax(axis=1)[ok]
            recall = [np.mean(pred[true[ok] == c] == c) for c in np.unique(true[ok])]
            result[f"{name}/balanced_accuracy"] = float(np.mean(recall))
    return result


class _Reader:
    """onnxruntime's calibration data reader over a batch of windows, one at a time."""

    def __init__(self, windows: np.ndarray):
        self.windows = iter(windows[:, None])

    def get_next(self):
        w = next(self.windows, None)
        return None if w is None else {"imu": w}


def _float_nodes(path: Path) -> list[str]:
    """The graph's nodes before the backbone's first convolution (the pipeline's product and min-max scaling)."""
    import onnx

    model = onnx.load(str(path))
    names = []
    for node in model.graph.node:
        if node.op_type == "Conv":
            break
        names.append(node.name)
    return names


def int8(fp32: Path, out: Path, calibration: np.ndarray, fmt: str) -> None:
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    with tempfile.TemporaryDirectory() as tmp:
        prepared = Path(tmp) / "prepared.onnx"
        quant_pre_process(str(fp32), str(prepared), skip_symbolic_shape=True)
        quantize_static(str(prepared), str(out), _Reader(calibration),
                        quant_format=QuantFormat.QDQ if fmt == "QDQ" else QuantFormat.QOperator,
                        # QOperator's integer kernels on x86 want unsigned activations (U8S8)
                        activation_type=QuantType.QInt8 if fmt == "QDQ" else QuantType.QUInt8,
                        weight_type=QuantType.QInt8, per_channel=True,
                        # 7-bit weights: x86 CPUs without VNNI saturate u8×s8 products in int16 (on the getting-started
                        # model: phase RMSE +1.38 points without, +0.06 with)
                        reduce_range=True,
                        calibrate_method=CalibrationMethod.MinMax, nodes_to_exclude=_float_nodes(prepared))


def fp16(fp32: Path, out: Path) -> None:
    import onnx
    from onnxruntime.transformers.float16 import convert_float_to_float16

    model = convert_float_to_float16(onnx.load(str(fp32)), keep_io_types=True)
    _sort_nodes(model.graph)  # the converter appends its input casts at the end; ONNX wants producers first
    onnx.save_model(model, str(out))


def _sort_nodes(graph) -> None:
    """Order ``graph``'s nodes so that every input is produced before it is read (Kahn's algorithm)."""
    known = {i.name for i in graph.input} | {i.name for i in graph.initializer} | {""}
    pending, ordered = list(graph.node), []
    while pending:
        ready = [n for n in pending if all(i in known for i in n.input)]
        if not ready:
            raise ConfigError("--quantize fp16: the converted graph has a cycle or an input nobody produces")
        for n in ready:
            ordered.append(n)
            known.update(n.output)
        pending = [n for n in pending if all(n is not r for r in ready)]
    del graph.node[:]
    graph.node.extend(ordered)


def check_precision(precision: str) -> None:
    if precision not in PRECISIONS:
        raise ConfigError(f"--quantize must be {' or '.join(PRECISIONS)}, got {precision!r}")


def quantize(fp32: Path, out: Path, loaded: LoadedModel, precision: str, n: int) -> dict[str, Any]:
    """Write ``out``, the ``precision`` (int8 or fp16) form of the fp32 model ``fp32``; returns what the metadata
    records: the precision, the int8 format chosen, the test split's metrics for fp32 and for it, their change."""
    check_precision(precision)
    calibration, test, truth = calibration_and_test(loaded, n)
    if test.shape[0] == 0:
        raise CheckpointError(f"{loaded.path}: its test split holds no window of {n} samples to measure the change on")
    tasks = dict(loaded.module.tasks)
    base = score(fp32, test, truth, tasks)
    candidates, failed = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in (("QDQ", "QOperator") if precision == "int8" else ("fp16",)):
            path = Path(tmp) / f"{fmt}.onnx"
            try:
                int8(fp32, path, calibration, fmt) if precision == "int8" else fp16(fp32, path)
                candidates[fmt] = (score(path, test, truth, tasks), path.read_bytes())
            except Exception as exc:  # noqa: BLE001 - a format the quantizer cannot make of this graph: say why
                failed[fmt] = f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
                log.info(f"{fmt}: not made ({failed[fmt]})")
        if not candidates:
            raise ConfigError(f"--quantize {precision}: onnxruntime could not quantize the model ("
                              + "; ".join(f"{f}: {why}" for f, why in failed.items()) + ")")

        def cost(item):
            metrics = item[1][0]
            return tuple(abs(metrics[k] - base[k]) for k in sorted(base, key=lambda k: not k.endswith("rmse")))

        fmt, (metrics, blob) = min(candidates.items(), key=cost)
    out.write_bytes(blob)
    record = {"precision": precision, "format": fmt if precision == "int8" else None,
              "calibration_windows": int(calibration.shape[0]) if precision == "int8" else 0,
              "test_windows": int(test.shape[0]), "fp32": base, "quantized": metrics,
              "change": {k: metrics[k] - base[k] for k in base},
              "candidates": {f: m for f, (m, _) in candidates.items()}, "failed": failed}
    log.info(f"Quantized to {precision}{f' ({fmt})' if precision == 'int8' else ''} on {test.shape[0]} test windows: "
             + ", ".join(f"{k} {base[k]:.4g} → {metrics[k]:.4g}" for k in base))
    return record
