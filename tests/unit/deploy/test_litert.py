"""A LiteRT (TFLite) export (`exotask export --out model.tflite --quantize int8`): full-integer, every operator one
TensorFlow Lite Micro has, run by the real TFLM interpreter to parity with the fp32 graph on the checkpoint's test
windows; its metadata inside the flatbuffer and beside it; a C header; StreamPredictor runs it like an .onnx."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("litert_torch", reason="install exotask[litert] for the LiteRT tests")
pytest.importorskip("tflite_micro", reason="install exotask[litert] for the LiteRT tests")

from exotask.deploy.export import export_model  # noqa: E402
from exotask.errors import ConfigError  # noqa: E402
from exotask.recordings.synth import SynthSettings, generate  # noqa: E402
from exotask.stream import StreamError, StreamPredictor, read_metadata  # noqa: E402

#: the operators of TFLM's op resolver (tflite-micro's all-ops list) that an exotask model may use
TFLM_OPS = {"CONV_2D", "DEPTHWISE_CONV_2D", "FULLY_CONNECTED", "MAX_POOL_2D", "AVERAGE_POOL_2D", "RESHAPE",
            "TRANSPOSE", "QUANTIZE", "DEQUANTIZE", "ADD", "MUL", "SUB", "CONCATENATION", "RELU", "SQUEEZE",
            "EXPAND_DIMS", "SOFTMAX", "MEAN", "PAD", "STRIDED_SLICE"}


@pytest.fixture(scope="module")
def lite(two_task_ckpt, tmp_path_factory):
    out = tmp_path_factory.mktemp("litert") / "model.tflite"
    meta = export_model(two_task_ckpt, out, quantize="int8")
    return out, meta


def test_the_int8_flatbuffer_is_full_integer_and_runs_on_tflm_to_parity(lite):
    out, meta = lite
    assert out.is_file() and out.with_suffix(".json").is_file() and out.with_suffix(".h").is_file()
    assert read_metadata(out) == meta == json.loads(out.with_suffix(".json").read_text())
    assert meta["format"] == "exotask-litert" and meta["costs"]["file_bytes"] == out.stat().st_size
    from ai_edge_litert.interpreter import Interpreter

    interpreter = Interpreter(model_path=str(out))
    assert set(meta["litert"]["operators"]) <= TFLM_OPS, set(meta["litert"]["operators"]) - TFLM_OPS
    assert {"CONV_2D", "FULLY_CONNECTED"} <= set(meta["litert"]["operators"])
    assert all(d["dtype"] == np.int8 for d in interpreter.get_input_details() + interpreter.get_output_details())
    lite_meta = meta["litert"]
    assert lite_meta["arena_bytes"] and 1_000 < lite_meta["arena_bytes"] < 200_000
    assert {t: v["decoding"] for t, v in lite_meta["tasks"].items()} == {"gait_phase": "angle", "terrain": "softmax"}
    # TFLM against the fp32 graph on the test windows (this fixture's terrain head, 2 epochs on 3 cycles, has
    # near ties that 8 bits flip: the bar of 99 % is measured on trained models by bench/bench_litert.py)
    precision = meta["precision"]
    assert precision["precision"] == "int8" and precision["runtime"] == "tflite-micro"
    assert precision["test_windows"] > 30
    assert precision["parity"]["gait_phase/within_1"] >= 0.99
    assert precision["parity"]["terrain/same_class"] >= 0.95
    assert abs(precision["change"]["gait_phase/rmse"]) < 1.0


def test_stream_predictor_runs_the_tflite_like_the_onnx(lite, exported):
    out, _ = lite
    walk = generate(SynthSettings(subjects=1, terrains=["level_walking", "stair_ascent"], cadences=[100],
                                  seconds=8.0, seed=21))
    imu = np.concatenate([r.imu for r in walk])
    mine, theirs = StreamPredictor(out), StreamPredictor(exported[1])
    d, same, ok = [], [], []
    for s in imu:
        a, b = mine.update(s), theirs.update(s)
        assert (a is None) == (b is None)
        if a is not None:
            dd = abs(a["gait_phase"] - b["gait_phase"])
            d.append(min(dd, 100 - dd))
            same.append(a["terrain"] == b["terrain"])
            ok.append(a["window_ok"] == b["window_ok"])
            assert set(a["terrain_p"]) == set(b["terrain_p"])
    # int8 against fp32 on this one-epoch fixture (the bar on trained models: bench/bench_litert.py)
    assert np.median(d) < 0.5 and np.mean(np.array(d) <= 1.0) >= 0.95 and np.mean(same) >= 0.95 and all(ok)
    batch = np.stack([imu[i : i + mine.window] for i in range(0, 200, 50)])
    phase, terrain = mine.predict_windows(batch)
    assert phase.shape == (4,) and terrain.shape == (4, 3)


def test_the_c_header_holds_the_model_and_what_runs_around_it(lite, tmp_path):
    out, meta = lite
    header = out.with_suffix(".h").read_text()
    assert f"#define EXOTASK_WINDOW {meta['input']['window_samples']}" in header
    assert f"exotask_model_len = {out.stat().st_size};" in header
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to check the header compiles")
    main = tmp_path / "main.c"
    main.write_text(f'#include "{out.with_suffix(".h")}"\n#include <stdio.h>\n'
                    "int main(void) { unsigned s = 0;"
                    " for (unsigned i = 0; i < exotask_model_len; i++) s += exotask_model[i];"
                    ' printf("%u %d %d %s\\n", exotask_model_len, EXOTASK_LENGTH,'
                    " exotask_band_start[EXOTASK_LENGTH - 1],"
                    " exotask_classes_terrain[2]); return (int)(s == 0); }\n")
    subprocess.run([cc, "-std=c11", "-Wall", "-Werror", "-Wno-unused-variable", "-Wno-unused-const-variable",
                    str(main), "-o", str(tmp_path / "main")], check=True)
    printed = subprocess.run([str(tmp_path / "main")], capture_output=True, text=True, check=True).stdout.split()
    blob = out.read_bytes()
    assert int(printed[0]) == len(blob) and printed[3] == "stair_descent"
    assert int(printed[2]) == meta["litert"]["pipeline_band"]["starts"][-1]


def test_what_a_tflite_cannot_be_is_one_line_and_nothing_written(two_task_ckpt, tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="fp32 or full-integer int8"):
        export_model(two_task_ckpt, tmp_path / "m.tflite", quantize="fp16")
    import builtins

    real = builtins.__import__

    def no_converter(name, *args, **kwargs):
        if name.startswith("litert_torch"):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(builtins, "__import__", no_converter)
        with pytest.raises(ConfigError, match=r"pip install 'exotask\[litert\]'"):
            export_model(two_task_ckpt, tmp_path / "m.tflite")
    assert not any(tmp_path.iterdir())
    import litert_torch

    def fails(*args, **kwargs):
        raise RuntimeError("an operator it cannot lower\nand a long trace")

    monkeypatch.setattr(litert_torch, "convert", fails)
    with pytest.raises(ConfigError, match=r"litert-torch could not convert .* \(RuntimeError: an operator it cannot"
                                          r" lower\)$"):
        export_model(two_task_ckpt, tmp_path / "m.tflite")
    assert not any(tmp_path.iterdir())


def test_a_tflite_exotask_did_not_write_is_one_line(lite, tmp_path):
    out, _ = lite
    truncated = tmp_path / "cut.tflite"
    truncated.write_bytes(out.read_bytes()[:5000])
    junk = tmp_path / "junk.tflite"
    junk.write_bytes(b"\x00" * 64)
    for p in (truncated, junk):
        with pytest.raises(StreamError, match="not a LiteRT model|exotask did not write"):
            StreamPredictor(p)


def test_neither_the_core_nor_the_streaming_side_imports_a_converter():
    code = ("import sys, exotask.deploy.export, exotask.stream, exotask.cli; "
            "print(sorted(m for m in ('litert_torch', 'ai_edge_litert', 'tflite_micro', 'torchao')"
            " if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_the_microcontroller_code_gives_the_predictors_input_tensor_and_outputs(lite, tmp_path):
    """examples/mcu/exotask_mcu.h, built on this machine with the export's header: its int8 input tensor for every
    sample of a walk with a NaN burst is the Python predictor's, and TFLM fed with it gives StreamPredictor's
    outputs (what the board runs, but for the TFLM C++ glue)."""
    from pathlib import Path

    from exotask.deploy.window import decode, dequantize, prepare, quantize

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    out, meta = lite
    mcu = Path(__file__).parents[3] / "examples" / "mcu"
    exe = tmp_path / "host_check"
    subprocess.run([cc, "-std=c11", "-O2", "-Wall", "-Werror", "-Wno-unused-variable", "-Wno-unused-const-variable",
                    "-Wno-unused-function", f"-I{mcu}", "-include", str(out.with_suffix(".h")),
                    str(mcu / "host_check.c"), "-lm", "-o", str(exe)], check=True)
    walk = generate(SynthSettings(subjects=1, terrains=["stair_descent"], cadences=[100], seconds=6.0, seed=8))
    imu = np.round(walk[0].imu.astype(np.float64), 5)
    imu[150:153, 1] = np.nan
    text = "\n".join(" ".join(f"{v:.5f}" for v in row) for row in imu) + "\n"
    lines = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout.splitlines()
    c_rows = np.array([[int(v) for v in line.split()] for line in lines])
    n, lite_meta = meta["input"]["window_samples"], meta["litert"]
    assert len(c_rows) == len(imu) - n + 1

    held = imu.astype(np.float32).copy()  # the predictor's NaN hold: the channel's last finite value
    for i in range(len(held)):
        bad = ~np.isfinite(held[i])
        held[i, bad] = held[i - 1, bad] if i else 0.0
    starts = np.array(lite_meta["pipeline_band"]["starts"], dtype=np.int32)
    weights = np.array(lite_meta["pipeline_band"]["weights"], dtype=np.float32)
    spec = lite_meta["inputs"][0]
    predictor = StreamPredictor(out)
    ok = [o["window_ok"] for o in (predictor.update(s) for s in imu.astype(np.float32)) if o is not None]
    assert [bool(r) for r in c_rows[:, 0]] == ok and not all(ok)
    py = np.stack([quantize(prepare(held[i - n + 1 : i + 1], starts, weights, lite_meta["minmax_eps"])[0],
                            spec["scale"], spec["zero_point"]).ravel() for i in range(n - 1, len(held))])
    diff = np.abs(c_rows[:, 1:] - py.astype(int))
    assert diff.max() <= 1 and np.mean(diff == 0) > 0.999  # float sums in another order: 1 step at a rounding edge

    from tflite_micro.python.tflite_micro import runtime

    interpreter = runtime.Interpreter.from_bytes(out.read_bytes())
    predictor.reset()
    streamed = [o for o in (predictor.update(s) for s in imu.astype(np.float32)) if o is not None]
    outs = lite_meta["outputs"]
    same_class = []
    for row, ref, o in list(zip(c_rows, py, streamed))[::10]:
        results = []
        for x in (row[1:], ref):  # the C code's input, the Python predictor's
            interpreter.set_input(x.astype(np.int8).reshape(1, 6, -1), 0)
            interpreter.invoke()
            results.append((interpreter.get_output(0).copy(), interpreter.get_output(1).copy()))
        if np.array_equal(row[1:], ref):
            assert all(np.array_equal(a, b) for a, b in zip(*results))  # one input, one output: TFLM is exact
        phase = decode("angle", dequantize(results[0][0], outs[0]["scale"], outs[0]["zero_point"]))[0]
        d = abs(phase - o["gait_phase"])  # against LiteRT's interpreter in StreamPredictor
        assert min(d, 100 - d) < 1.0
        same_class.append(meta["tasks"]["terrain"]["class_names"][int(np.argmax(results[0][1]))] == o["terrain"])
    assert np.mean(same_class) >= 0.9  # the two runtimes' int8 kernels round apart at this weak head's near ties
