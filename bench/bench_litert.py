"""A model on a microcontroller's terms: each checkpoint exported as fp32 and int8 ONNX and as fp32 and full-integer
int8 LiteRT, with sizes, TensorFlow Lite Micro's tensor arena, the int8 model run by TFLM against the fp32 graph on
the checkpoint's test windows, and per-update latency of each through StreamPredictor, timed in alternation.

    python bench/bench_litert.py --ckpt runs/wearer/model.ckpt [--ckpt MORE] [--updates 5000]
        [--write docs/results/bench-litert.md]

Latency here is this PC's (onnxruntime; LiteRT's interpreter with its default XNNPACK delegate; TFLM's reference
kernels, which no board uses: a Cortex-M7 build takes the CMSIS-NN kernels). Flash for a board: the flatbuffer
and the pipeline's banded map (int16 starts, float32 weights); RAM: TFLM's arena and the ring buffer
(2 × window × 6 float32).
"""

from __future__ import annotations

import argparse
import logging
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit  # noqa: E402

from exotask.deploy.export import export_model  # noqa: E402
from exotask.recordings.synth import SynthSettings, generate  # noqa: E402
from exotask.stream import StreamPredictor  # noqa: E402


def tflm_ms(path: Path, meta: dict, runs: int = 200) -> float:
    from tflite_micro.python.tflite_micro import runtime

    interpreter = runtime.Interpreter.from_bytes(path.read_bytes())
    spec = meta["litert"]["inputs"][0]
    x = np.random.default_rng(0).integers(-128, 128, size=spec["shape"]).astype(np.int8)
    t = time.perf_counter()
    for _ in range(runs):
        interpreter.set_input(x, 0)
        interpreter.invoke()
    return (time.perf_counter() - t) / runs * 1e3


def latency(paths: dict[str, Path], rate: float, updates: int) -> dict[str, np.ndarray]:
    walk = generate(SynthSettings(subjects=1, terrains=["level_walking"], cadences=[100], seconds=30, rate=rate))[0]
    predictors = {k: StreamPredictor(p) for k, p in paths.items()}
    n = next(iter(predictors.values())).window
    stream = np.resize(walk.imu, (updates + n + 200, 6)).astype(np.float32)
    for s in stream[:n + 200]:
        for p in predictors.values():
            p.update(s)
    times = {k: np.zeros(updates) for k in paths}
    order = list(paths)
    for i in range(updates):
        s = stream[n + 200 + i]
        for k in order if i % 2 else order[::-1]:
            t0 = time.perf_counter()
            predictors[k].update(s)
            times[k][i] = time.perf_counter() - t0
    return times


def one(ckpt: Path, tmp: Path, updates: int) -> list[str]:
    paths = {"ONNX fp32": tmp / "m.onnx", "ONNX int8": tmp / "m_int8.onnx", "LiteRT fp32": tmp / "m.tflite",
             "LiteRT int8": tmp / "m_int8.tflite"}
    metas, seconds = {}, {}
    for name, p in paths.items():
        t = time.perf_counter()
        metas[name] = export_model(ckpt, p, quantize="int8" if "int8" in name else None)
        seconds[name] = time.perf_counter() - t
    lite = metas["LiteRT int8"]
    rate = float(lite["input"]["rate_hz"])
    times = latency(paths, rate, updates)
    band = lite["litert"]["pipeline_band"]
    band_bytes = band["length"] * (2 + 4 * band["width"])
    prec = lite["precision"]
    lines = [f"## `{ckpt}`", "",
             f"Window {lite['input']['window_samples']} samples at {rate:g} Hz; tasks {', '.join(lite['tasks'])};"
             f" test split of the checkpoint: {prec.get('test_windows', 0)} windows scored by TFLM.", "",
             "| model | file | export s | update p50 ms | p99 ms |", "|---|---|---|---|---|"]
    for name, p in paths.items():
        q = np.percentile(times[name], [50, 99]) * 1e3
        lines.append(f"| {name} | {p.stat().st_size / 1024:.0f} KiB | {seconds[name]:.0f} | {q[0]:.3f} | {q[1]:.3f} |")
    lines += ["", f"- **On a board (int8 LiteRT):** flash {lite['costs']['file_bytes'] / 1024:.0f} KiB (the"
              f" flatbuffer) + {band_bytes / 1024:.1f} KiB (the banded map: {band['length']} records × {band['width']}"
              f" weights; the dense matrix would be {band['length'] * lite['input']['window_samples'] * 4 / 1024:.0f}"
              f" KiB); RAM: TFLM arena {lite['litert']['arena_bytes']} bytes + ring buffer"
              f" {2 * lite['input']['window_samples'] * 6 * 4} bytes + the resampled window {6 * band['length'] * 4}"
              f" bytes; operators {', '.join(lite['litert']['operators'])}.",
              f"- TFLM's reference kernels on this PC: {tflm_ms(paths['LiteRT int8'], lite):.2f} ms per window."]
    if prec.get("fp32"):
        change = ", ".join(f"{k} {prec['fp32'][k]:.4g} → {prec['quantized'][k]:.4g} ({prec['change'][k]:+.4g})"
                           for k in prec["fp32"])
        parity = ", ".join(f"{k} {v:.4g}" for k, v in prec["parity"].items())
        lines += [f"- **TFLM int8 against the fp32 graph** on the test windows: {change}; {parity}."]
    onnx8 = metas["ONNX int8"]["precision"]
    lines += [f"- ONNX int8 ({onnx8.get('format')}) on the same split: "
              + ", ".join(f"{k} {onnx8['fp32'][k]:.4g} → {onnx8['quantized'][k]:.4g}" for k in onnx8["fp32"]) + ".", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", type=Path, action="append", required=True)
    ap.add_argument("--updates", type=int, default=5000)
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    import onnxruntime

    lines = ["# Small boards and microcontrollers: LiteRT and int8", "",
             f"`{command()}`, {time.strftime('%Y-%m-%d')}, {platform.machine()}, onnxruntime {onnxruntime.__version__};"
             f" {args.updates} updates per model in alternation, one thread each.", ""]
    t0 = time.perf_counter()
    for ckpt in args.ckpt:
        with tempfile.TemporaryDirectory() as tmp:
            lines += one(ckpt, Path(tmp), args.updates)
    lines.append(f"Total {time.perf_counter() - t0:.0f} s.")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
