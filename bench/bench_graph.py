"""The exported graph's own latency, change by change: the graph as exported before (``filed``), as exported now,
and what else was tried, each a bare onnxruntime call on a prepared window, timed in alternation in one process.

    python bench/bench_graph.py [--ckpt MODEL] [--runs 20000] [--write docs/results/bench-graph.md]

Variants, all of the same checkpoint, one intra-op thread, batch 1:

- ``filed``: the graph as exotask exported it when the 25 % target was set: the resampling product
  ``window_map @ imu`` (records × channels), the minima and maxima computed twice (once for the window's scale,
  once for min-max scaling), then a transpose to channels first;
- ``now``: what ``exotask export`` writes: ``imu^T @ window_map^T`` gives channels first directly, the reductions
  run along contiguous memory once and serve both uses, no transpose;
- ``now, optimisation off`` / ``basic``: onnxruntime's graph optimisation levels (the default is all);
- ``now, conv as 2-D``: every Conv1d and MaxPool as a 2-D operator of height 1, so onnxruntime's NCHWc layout
  (blocked convolutions on x86) can take them;
- ``backbone + heads only``: the convolutions and heads on a ready input, no pipeline and no decoding: the floor
  any change to the pipeline or the decodings can reach.

Without ``--ckpt`` the model is trained here on the synthetic default (1 epoch; latency does not depend on the
weights), as ``bench/bench_stream.py`` does.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch
from onnx import helper, numpy_helper

sys.path.insert(0, str(Path(__file__).parent))
from bench_stream import train_default  # noqa: E402
from report import command, emit  # noqa: E402

from exotask.deploy.export import to_onnx, training_rate  # noqa: E402
from exotask.deploy.graph import DeployGraph  # noqa: E402
from exotask.deploy.litert import DeployCore  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402


class FiledGraph(DeployGraph):
    """The input pipeline as it was exported before: records × channels, reductions twice, a transpose."""

    def inputs(self, imu: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        w = torch.matmul(self.window_map_t.T, imu)  # (batch, length, 6)
        scale = torch.cat([w.amin(dim=1), w.amax(dim=1)], dim=1)
        lo, hi = w.amin(dim=1, keepdim=True), w.amax(dim=1, keepdim=True)
        return self.minmax(w, lo, hi).transpose(1, 2), scale


def as_2d(src: Path, dst: Path) -> Path:
    """Every Conv and MaxPool of ``src`` as a 2-D operator of height 1 (an Unsqueeze before the first Conv; the
    flattening Reshape before the heads keeps the element order)."""
    model = onnx.load(str(src))
    g = model.graph
    inits = {i.name: i for i in g.initializer}
    nodes = list(g.node)
    first = next(i for i, n in enumerate(nodes) if n.op_type == "Conv")
    x = nodes[first].input[0]
    g.initializer.append(numpy_helper.from_array(np.array([2], dtype=np.int64), "height_axis"))
    nodes[first].input[0] = x + "_4d"
    for n in nodes:
        if n.op_type not in ("Conv", "MaxPool"):
            continue
        if n.op_type == "Conv":
            w = inits[n.input[1]]
            w.CopyFrom(numpy_helper.from_array(numpy_helper.to_array(w)[:, :, None, :], w.name))
        for a in n.attribute:
            if a.name in ("kernel_shape", "strides", "dilations"):
                a.ints[:] = [1, *a.ints]
            elif a.name == "pads":
                a.ints[:] = [0, a.ints[0], 0, a.ints[1]]
    nodes.insert(first, helper.make_node("Unsqueeze", [x, "height_axis"], [x + "_4d"]))
    del g.node[:]
    g.node.extend(nodes)
    del g.value_info[:]
    onnx.save(model, str(dst))
    return dst


def session(path: Path, level=ort.GraphOptimizationLevel.ORT_ENABLE_ALL) -> ort.InferenceSession:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = level
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", type=Path, default=None, help="model with gait_phase and terrain (default: train one)")
    ap.add_argument("--runs", type=int, default=20000)
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as work:
        tmp = Path(work)
        ckpt = args.ckpt or train_default(tmp)
        loaded = load_model(ckpt)
        tasks = [t for t in ("gait_phase", "terrain") if t in loaded.module.tasks]
        rate = training_rate(loaded.meta)
        n = loaded.pipeline.window_samples(rate, loaded.pipeline.deployed_seconds())
        now = DeployGraph(loaded.module, loaded.pipeline, n, tasks).eval()
        filed = FiledGraph(loaded.module, loaded.pipeline, n, tasks).eval()
        imu = torch.randn(4, n, 6)
        with torch.no_grad():  # the two pipelines give one model
            gap = max(float((a - b).abs().max()) for a, b in zip(now(imu), filed(imu)))
        paths = {"filed": to_onnx(filed, torch.zeros(2, n, 6), tmp / "filed.onnx"),
                 "now": to_onnx(now, torch.zeros(2, n, 6), tmp / "now.onnx")}
        paths["now, conv as 2-D"] = as_2d(paths["now"], tmp / "now2d.onnx")
        ready = now.windows(torch.zeros(2, n, 6))
        core = DeployCore(now).eval()  # the export's own backbone-and-heads module
        if core.scaled:
            raise SystemExit("a head of this checkpoint reads the window's scale: the floor variant takes one input")
        paths["backbone + heads only"] = to_onnx(core, ready, tmp / "floor.onnx")
        window = np.random.default_rng(0).normal(size=(1, n, 6)).astype(np.float32)
        prepared = now.windows(torch.from_numpy(window)).numpy()
        runs = {name: (session(p), prepared if name == "backbone + heads only" else window)
                for name, p in paths.items()}
        runs["now, optimisation basic"] = (session(paths["now"], ort.GraphOptimizationLevel.ORT_ENABLE_BASIC), window)
        runs["now, optimisation off"] = (session(paths["now"], ort.GraphOptimizationLevel.ORT_DISABLE_ALL), window)
        nodes = {name: len(onnx.load(str(p)).graph.node) for name, p in paths.items()}
        order = ["filed", "now", "now, optimisation basic", "now, optimisation off", "now, conv as 2-D",
                 "backbone + heads only"]
        times: dict[str, list[float]] = {k: [] for k in order}
        for _ in range(200):  # warm up
            for k in order:
                runs[k][0].run(None, {"imu": runs[k][1]})
        t0 = time.perf_counter()
        for _ in range(args.runs):
            for k in order:
                s, x = runs[k]
                a = time.perf_counter()
                s.run(None, {"imu": x})
                times[k].append(time.perf_counter() - a)
        seconds = time.perf_counter() - t0
    p50 = {k: float(np.percentile(v, 50)) * 1e3 for k, v in times.items()}
    lines = ["# The exported graph's latency, change by change", "",
             f"`{command()}` on {platform.machine()} ({platform.processor() or platform.platform()}), onnxruntime"
             f" {ort.__version__}, one intra-op thread, batch 1, {args.runs} runs of each variant in alternation"
             f" ({seconds:.0f} s); window {n} samples at {rate:g} Hz, tasks {', '.join(tasks)}; checkpoint"
             f" {'trained here (synthetic default, 1 epoch)' if args.ckpt is None else args.ckpt}. The filed and the"
             f" current pipeline give the same outputs to {gap:.1e}.", "",
             "| variant | nodes | p50 ms | p99 ms | mean ms | p50 vs filed |", "|---|---|---|---|---|---|"]
    for k in order:
        v = np.array(times[k]) * 1e3
        lines.append(f"| {k} | {nodes.get(k, nodes['now'])} | {p50[k]:.4f} | {np.percentile(v, 99):.4f} |"
                     f" {v.mean():.4f} | {p50[k] / p50['filed']:.3f}× |")
    floor = p50["backbone + heads only"] / p50["filed"]
    lines += ["", f"The current export takes {100 * (1 - p50['now'] / p50['filed']):.1f} % less time than the filed"
              f" one. The backbone and heads alone take {100 * floor:.0f} % of the filed graph's time: a pipeline and"
              f" decodings of no cost at all would make the graph {100 * (1 - floor):.0f} % faster, no more."]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
