"""``exotask export --out model.tflite [--quantize int8]``: the backbone and heads as a LiteRT (TFLite) flatbuffer,
for LiteRT on a small Linux board and TensorFlow Lite Micro (TFLM) on a microcontroller.

The converter is litert-torch (the ``litert`` extra), imported here only, and only when a ``.tflite`` is asked
for. int8 is full-integer: torch's PT2E static quantization (symmetric, per-channel weights) calibrated on windows
of the checkpoint's own training data, converted with int8 input and outputs, every operator an integer kernel
that TFLM has (CONV_2D, MAX_POOL_2D, FULLY_CONNECTED, RESHAPE, TRANSPOSE, QUANTIZE).

What is not in the flatbuffer runs beside it, in numpy (:mod:`exotask.deploy.window`: :class:`StreamPredictor`
on a Pi) or in C (``examples/mcu``): the input pipeline (the banded resampling map and min-max scaling) and each
task's decoding (softmax, angle or identity; TFLM has no ``atan2``). The metadata, embedded in the flatbuffer
(its ``exotask`` metadata entry) and written beside it as ``.json``, holds all of it. Beside the model are also
a C header with the model as an array and everything the board needs (``<name>.h``), and the accuracy of the
model run by the real TFLM interpreter against the fp32 graph on the checkpoint's test windows.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ..data.pipeline import MINMAX_EPS, linear_map
from ..errors import CheckpointError, ConfigError
from ..fileio import atomic_write_text
from ..model.checkpoint import LoadedModel
from .format import LITERT_FORMAT, LITERT_METADATA
from .graph import DeployGraph
from .quantize import calibration_and_test, metrics
from .window import DECODINGS, LiteIO, as_tensor, banded, decode

log = logging.getLogger(__name__)

#: test windows the TFLM interpreter scores (its reference kernels take about 1.5 ms a window on a PC)
TFLM_WINDOWS = 1000


class DeployCore(nn.Module):
    """The exported graph's backbone and heads alone: ``forward(x[, scale])`` with ``x`` the pipeline's output
    ``(batch, 6, length)`` in [0, 1] (and each window's scale ``(batch, 12)`` when a head reads it) → each task's
    raw output, in ``graph.tasks`` order."""

    def __init__(self, graph: DeployGraph):
        super().__init__()
        self.deployed = graph  # not "graph": torch.fx's own attribute
        self.scaled = any(t in graph.module.window_scale for t in graph.tasks)

    def forward(self, x: torch.Tensor, scale: torch.Tensor | None = None) -> tuple[torch.Tensor, ...]:
        g = self.deployed
        feats = g.module.backbone(x, set(g.attach.values()))
        return tuple(g.module.heads[t](feats[g.attach[t]], scale) if t in g.module.window_scale
                     else g.module.heads[t](feats[g.attach[t]]) for t in g.tasks)


def decoding_of(name: str, task: Any, width: int) -> str:
    """Which of :data:`DECODINGS` the task's own ``export_decode`` is (checked on random raw outputs)."""
    raw = torch.randn(32, width, generator=torch.Generator().manual_seed(0)) * 3
    with torch.no_grad():
        got = np.asarray(task.export_decode(raw), dtype=np.float64)
    for kind in DECODINGS:
        if kind == "angle" and width != 2:
            continue
        ref = decode(kind, raw.numpy())
        if ref.size == got.size and np.allclose(ref.reshape(got.shape), got, atol=1e-4):
            return kind
    raise ConfigError(f"task {name}: its decoding (export_decode) is none of {', '.join(DECODINGS)}, which is all a"
                      " .tflite's board computes; export it to .onnx (its decoding is then part of the graph)")


def _converter():
    try:
        with _quiet():  # torchao reports the CUDA kernels it cannot load on a CPU
            import litert_torch
            from litert_torch.quantize import pt2e_quantizer
            from litert_torch.quantize.quant_config import QuantConfig
            from torchao.quantization.pt2e import quantize_pt2e
    except ImportError:
        raise ConfigError("exporting to .tflite needs litert-torch: pip install 'exotask[litert]'") from None
    return litert_torch, pt2e_quantizer, QuantConfig, quantize_pt2e


@contextlib.contextmanager
def _quiet():
    """litert-torch, TensorFlow Lite and TFLM print to the process's stdout and stderr: not the user's business."""
    loggers = [logging.getLogger(n) for n in ("litert_torch", "absl", "jax", "torch.export", "torch._export")]
    levels = [lg.level for lg in loggers]
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for lg in loggers:
            lg.setLevel(logging.ERROR)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


def convert(core: DeployCore, example: tuple[torch.Tensor, ...], calibration: Sequence[tuple[torch.Tensor, ...]],
            int8: bool) -> bytes:
    """The flatbuffer of ``core``: fp32, or full-integer int8 calibrated on ``calibration`` (input tuples)."""
    litert_torch, pt2e_quantizer, QuantConfig, quantize_pt2e = _converter()
    with _quiet(), torch.no_grad():
        if not int8:
            return bytes(litert_torch.convert(core, example).model_content())
        model = torch.export.export(core, example).module()
        quantizer = pt2e_quantizer.PT2EQuantizer().set_global(
            pt2e_quantizer.get_symmetric_quantization_config(is_per_channel=True, is_dynamic=False))
        model = quantize_pt2e.prepare_pt2e(model, quantizer)
        for args in calibration:
            model(*args)
        model = quantize_pt2e.convert_pt2e(model, fold_quantize=False)
        from torchao.quantization.pt2e import move_exported_model_to_eval

        move_exported_model_to_eval(model)  # an exported module has no .eval(); this is its form
        return bytes(litert_torch.convert(model, example,
                                          quant_config=QuantConfig(pt2e_quantizer=quantizer)).model_content())


def with_metadata(flatbuffer: bytes, meta: dict[str, Any]) -> bytes:
    """The flatbuffer with ``meta`` (JSON) as its ``exotask`` metadata entry (replacing an earlier one)."""
    import flatbuffers
    from ai_edge_litert import schema_py_generated as fb

    model = fb.ModelT.InitFromPackedBuf(flatbuffer, 0)
    entry = fb.BufferT()
    entry.data = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    model.buffers.append(entry)
    kept = [m for m in (model.metadata or []) if m.name not in (LITERT_METADATA, LITERT_METADATA.encode())]
    record = fb.MetadataT()
    record.name, record.buffer = LITERT_METADATA, len(model.buffers) - 1
    model.metadata = [*kept, record]
    builder = flatbuffers.Builder(len(flatbuffer) + 4096)
    builder.Finish(model.Pack(builder), file_identifier=b"TFL3")
    return bytes(builder.Output())


def _tflm(flatbuffer: bytes, arena: int | None = None):
    from tflite_micro.python.tflite_micro import runtime

    return runtime.Interpreter.from_bytes(flatbuffer, arena_size=arena)


def arena_bytes(flatbuffer: bytes, inputs: list[np.ndarray]) -> int | None:
    """The smallest TFLM tensor arena (bytes, to 64) in which the model runs (None without ``tflite-micro``)."""
    try:
        import tflite_micro  # noqa: F401
    except ImportError:
        return None

    def runs(size: int) -> bool:
        try:
            with _quiet():
                interpreter = _tflm(flatbuffer, size)
                for i, x in enumerate(inputs):
                    interpreter.set_input(x, i)
                interpreter.invoke()
            return True
        except Exception:  # noqa: BLE001 - too small: TFLM says so on stderr and raises
            return False

    lo, hi = 256, 1 << 16
    while not runs(hi):
        lo, hi = hi, hi * 2
        if hi > 1 << 26:
            return None
    while hi - lo > 64:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if runs(mid) else (mid, hi)
    return hi


def io_details(flatbuffer: bytes) -> tuple[list[dict], list[dict]]:
    """The flatbuffer's inputs and outputs: name, shape, dtype and quantization ``(scale, zero_point)``."""
    from ai_edge_litert.interpreter import Interpreter

    with _quiet():
        interpreter = Interpreter(model_content=flatbuffer)

    def plain(d):
        scale, zero = d["quantization"]
        return {"name": d["name"], "shape": [int(v) for v in d["shape"]], "dtype": np.dtype(d["dtype"]).name,
                "scale": float(scale), "zero_point": int(zero)}

    return [plain(d) for d in interpreter.get_input_details()], [plain(d) for d in interpreter.get_output_details()]


def run_tflm(flatbuffer: bytes, description: dict[str, Any], tasks: list[str],
             windows: np.ndarray) -> dict[str, np.ndarray]:
    """Each task's decoded output for raw windows ``(k, n, 6)``, run by the TFLM interpreter with the pipeline and
    decodings of :class:`exotask.deploy.window.LiteIO` around it (what a microcontroller runs)."""
    io = LiteIO(description, tasks)
    decoded: dict[str, list[np.ndarray]] = {t: [] for t in tasks}
    with _quiet():
        interpreter = _tflm(flatbuffer, description.get("arena_bytes"))
        for w in windows:
            for i, tensor in enumerate(io.tensors(w)):
                interpreter.set_input(tensor, i)
            interpreter.invoke()
            for t, value in zip(tasks, io.decoded([interpreter.get_output(i) for i in range(len(tasks))])):
                decoded[t].append(value[0])
    return {t: np.stack(v) for t, v in decoded.items()}


def operators(flatbuffer: bytes) -> list[str]:
    """The builtin operators the flatbuffer uses (what a board's TFLM op resolver must register)."""
    from ai_edge_litert import schema_py_generated as fb

    names = {v: k for k, v in vars(fb.BuiltinOperator).items() if not k.startswith("_")}
    model = fb.Model.GetRootAs(flatbuffer, 0)
    codes = [model.OperatorCodes(i) for i in range(model.OperatorCodesLength())]
    return sorted(names.get(max(c.BuiltinCode(), c.DeprecatedBuiltinCode()), "CUSTOM") for c in codes)


def describe(graph: DeployGraph, loaded: LoadedModel, n: int, flatbuffer: bytes) -> dict[str, Any]:
    """What runs around the flatbuffer: its inputs' and outputs' quantization, the banded resampling map, min-max
    scaling's epsilon and each task's decoding."""
    starts, weights = banded(linear_map(n, loaded.pipeline))
    ins, outs = io_details(flatbuffer)
    tasks = {}
    for t, spec in zip(graph.tasks, outs):
        width = int(np.prod(spec["shape"][1:]))
        tasks[t] = {"decoding": decoding_of(t, loaded.module.tasks[t], width), "raw_values": width}
    return {"inputs": ins, "outputs": outs, "tasks": tasks, "minmax_eps": MINMAX_EPS,
            "operators": operators(flatbuffer),
            "pipeline_band": {"length": int(weights.shape[0]), "width": int(weights.shape[1]),
                              "starts": starts.tolist(), "weights": weights.tolist()}}


def export_litert(loaded: LoadedModel, graph: DeployGraph, meta: dict[str, Any], out: Path, n: int,
                  precision: str | None) -> dict[str, Any]:
    """Write ``out`` (``.tflite``), its ``.json`` and its C header; returns the metadata (``meta`` completed)."""
    handlers = logging.root.handlers[:]  # the converter's libraries configure the root logger: messages twice
    try:
        return _export(loaded, graph, meta, out, n, precision)
    finally:
        logging.root.handlers[:] = handlers


def _export(loaded: LoadedModel, graph: DeployGraph, meta: dict[str, Any], out: Path, n: int,
            precision: str | None) -> dict[str, Any]:
    if precision not in (None, "int8"):
        raise ConfigError(f"a .tflite export is fp32 or full-integer int8 (--quantize int8), not {precision}")
    core = DeployCore(graph).eval()
    with torch.no_grad():
        x, scale = graph.inputs(torch.zeros(1, n, 6))
    example = (x, scale) if core.scaled else (x,)
    calibration: list[tuple[torch.Tensor, ...]] = []
    test = np.zeros((0, n, 6), np.float32)
    truth: dict[str, np.ndarray] = {}
    try:
        cal, test, truth = calibration_and_test(loaded, n)
    except CheckpointError:
        if precision == "int8":
            raise
    if precision == "int8":
        with torch.no_grad():
            for w in cal:
                xi, si = graph.inputs(torch.from_numpy(w[None]))
                calibration.append((xi, si) if core.scaled else (xi,))
    try:
        flatbuffer = convert(core, example, calibration, precision == "int8")
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - the converter's own failure: one line, nothing written
        raise ConfigError(f"litert-torch could not convert {loaded.path} to .tflite ({type(exc).__name__}:"
                          f" {str(exc).strip().splitlines()[0][:200] if str(exc).strip() else 'no message'})") from None
    lite = describe(graph, loaded, n, flatbuffer)
    probe = [as_tensor(v.numpy(), spec) for v, spec in zip(example, lite["inputs"])]
    lite["arena_bytes"] = arena_bytes(flatbuffer, probe)
    meta["format"] = LITERT_FORMAT
    meta["litert"] = lite
    meta["precision"] = {"precision": precision or "fp32"}
    if test.shape[0]:
        meta["precision"].update(_accuracy(flatbuffer, lite, graph, loaded, test[:TFLM_WINDOWS],
                                           {k: v[:TFLM_WINDOWS] for k, v in truth.items()}))
    for _ in range(4):  # the file's size, its own metadata included: a fixed point within a pass or two
        blob = with_metadata(flatbuffer, meta)
        if meta["costs"].get("file_bytes") == len(blob):
            break
        meta["costs"]["file_bytes"] = len(blob)
    from ..fileio import atomic_path

    with atomic_path(out, suffix=".tflite") as tmp:
        tmp.write_bytes(blob)
    atomic_write_text(out.with_suffix(".h"), c_header(blob, meta, out.stem))
    return meta


def _accuracy(flatbuffer: bytes, lite: dict, graph: DeployGraph, loaded: LoadedModel, test: np.ndarray,
              truth: dict[str, np.ndarray]) -> dict[str, Any]:
    """The TFLM-run model against the fp32 graph on the test windows: its metrics, theirs, and how far apart."""
    if lite["arena_bytes"] is None:
        return {"tflm": None}
    ours = run_tflm(flatbuffer, lite, graph.tasks, test)
    with torch.no_grad():
        ref_out = graph(torch.from_numpy(test))
    ref = {t: ref_out[2 * i].numpy() for i, t in enumerate(graph.tasks)}
    tasks = {t: loaded.module.tasks[t] for t in graph.tasks}
    base, mine = metrics(ref, truth, tasks), metrics(ours, truth, tasks)
    parity: dict[str, float] = {}
    for t in graph.tasks:
        if lite["tasks"][t]["decoding"] == "softmax":
            parity[f"{t}/same_class"] = float(np.mean(ours[t].argmax(1) == ref[t].argmax(1)))
        else:
            d = np.abs(ours[t].reshape(len(test), -1) - ref[t].reshape(len(test), -1))
            if lite["tasks"][t]["decoding"] == "angle":
                d = np.minimum(d, 100 - d)
            parity[f"{t}/max_abs_difference"] = float(d.max())
            parity[f"{t}/p99_abs_difference"] = float(np.percentile(d, 99))
            parity[f"{t}/within_1"] = float(np.mean(d.max(axis=1) <= 1.0))  # windows within 1 point (or unit)
    log.info(f"TFLM on {len(test)} test windows: " + ", ".join(f"{k} {base[k]:.4g} → {mine[k]:.4g}" for k in base)
             + "; " + ", ".join(f"{k} {v:.4g}" for k, v in parity.items()))
    return {"runtime": "tflite-micro", "test_windows": int(len(test)), "fp32": base, "quantized": mine,
            "change": {k: mine[k] - base[k] for k in base}, "parity": parity}


def c_header(blob: bytes, meta: dict[str, Any], name: str) -> str:
    """The model as a C array, and every constant a board needs around it (``examples/mcu`` reads them)."""
    lite, inp = meta["litert"], meta["input"]
    band = lite["pipeline_band"]
    frame = inp["frame"]
    kinds = {k: i for i, k in enumerate(DECODINGS)}
    guard = "EXOTASK_MODEL_" + "".join(c if c.isalnum() else "_" for c in name.upper()) + "_H"

    def floats(values) -> str:
        return ", ".join(f"{float(np.float32(v))!r}f" for v in values)  # always a point or an exponent

    lines = [f"/* generated by exotask export {meta['exotask_version']}: {name}.tflite and what runs around it */",
             f"#ifndef {guard}", f"#define {guard}", "#include <stdint.h>", "",
             f"#define EXOTASK_RATE_HZ {float(inp['rate_hz'])!r}f",
             f"#define EXOTASK_WINDOW {int(inp['window_samples'])}",
             f"#define EXOTASK_LENGTH {band['length']}", f"#define EXOTASK_BAND {band['width']}",
             f"#define EXOTASK_MINMAX_EPS {float(lite['minmax_eps'])!r}f",
             f"#define EXOTASK_ARENA_BYTES {lite['arena_bytes'] or 0}",
             f"#define EXOTASK_INPUTS {len(lite['inputs'])}", f"#define EXOTASK_TASKS {len(lite['tasks'])}",
             "enum exotask_decoding { " + ", ".join(f"EXOTASK_{k.upper()} = {i}" for k, i in kinds.items()) + " };",
             "", "/* inputs: quantization (scale, zero point; scale 0: float) */",
             f"static const float exotask_input_scale[{len(lite['inputs'])}] = {{"
             + floats(s["scale"] if s["dtype"] == "int8" else 0 for s in lite["inputs"]) + "};",
             f"static const int32_t exotask_input_zero_point[{len(lite['inputs'])}] = {{"
             + ", ".join(str(s["zero_point"]) for s in lite["inputs"]) + "};",
             "/* tasks, in output order: name, decoding, raw values, classes, output quantization */",
             f"static const char *const exotask_task_name[{len(lite['tasks'])}] = {{"
             + ", ".join(f'"{t}"' for t in lite["tasks"]) + "};",
             f"static const int exotask_task_decoding[{len(lite['tasks'])}] = {{"
             + ", ".join(f"EXOTASK_{v['decoding'].upper()}" for v in lite["tasks"].values()) + "};",
             f"static const int exotask_task_values[{len(lite['tasks'])}] = {{"
             + ", ".join(str(v["raw_values"]) for v in lite["tasks"].values()) + "};",
             f"static const float exotask_output_scale[{len(lite['tasks'])}] = {{"
             + floats(s["scale"] if s["dtype"] == "int8" else 0 for s in lite["outputs"]) + "};",
             f"static const int32_t exotask_output_zero_point[{len(lite['tasks'])}] = {{"
             + ", ".join(str(s["zero_point"]) for s in lite["outputs"]) + "};"]
    for t, spec in meta["tasks"].items():
        if spec["class_names"]:
            lines.append(f"static const char *const exotask_classes_{t}[{len(spec['class_names'])}] = {{"
                         + ", ".join(f'"{c}"' for c in spec["class_names"]) + "};")
    lines += ["/* the sensor's frame → the model's: acc' = A acc, gyro' = G gyro (row by row) */",
              "static const float exotask_frame_acc[9] = {" + floats(np.ravel(frame["acc_matrix"])) + "};",
              "static const float exotask_frame_gyro[9] = {" + floats(np.ravel(frame["gyro_matrix"])) + "};",
              "/* the pipeline's resampling and smoothing, banded: record r = sum_k w[r][k] * sample[start[r] + k] */",
              f"static const int16_t exotask_band_start[{band['length']}] = {{"
              + ", ".join(map(str, band["starts"])) + "};",
              f"static const float exotask_band_weight[{band['length']}][{band['width']}] = {{"
              + ", ".join("{" + floats(row) + "}" for row in band["weights"]) + "};", "",
              f"/* the flatbuffer ({len(blob)} bytes), aligned as TFLM wants */",
              f"static const unsigned int exotask_model_len = {len(blob)};",
              "static const unsigned char exotask_model[] __attribute__((aligned(16))) = {"]
    for i in range(0, len(blob), 24):
        lines.append("  " + ", ".join(f"0x{b:02x}" for b in blob[i : i + 24]) + ",")
    lines += ["};", f"#endif /* {guard} */", ""]
    return "\n".join(lines)
