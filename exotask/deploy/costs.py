"""What an exported model costs on the robot: parameters, multiply-accumulates per update, file size, the runtime's
peak memory for one update, and latency (``exotask export`` reports them and writes them into the metadata).

- **Parameters**: of the parts the graph runs (the backbone's blocks up to the deepest attach block, every
  exported head); BatchNorm's running statistics are not parameters.
- **MACs per update** (one window, batch 1): every ``Conv1d`` and ``Linear`` the graph runs, counted on a forward
  pass (output elements × inputs per output), and the pipeline's resampling product (the constant window matrix
  ``length × n_samples`` times 6 channels); BatchNorm, activations and min–max scaling are a few operations per
  element and are not counted.
- **Peak memory**: the resident memory (Linux's VmRSS) a fresh process grows by when it creates the streaming
  predictor's onnxruntime session for the file and streams through it (numpy and onnxruntime already imported:
  the runtime's and the model's share), measured in a subprocess so the exporting process's training stack is not
  counted; None where the system does not say.
- **Latency**: ``StreamPredictor.update`` on one new sample, percentiles over a few hundred updates in the same
  fresh process (one thread); ``bench/bench_device.py`` measures it on a board.
- **File size**: the ONNX file's bytes, these costs' own metadata included.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import torch
from torch import nn

from .graph import DeployGraph, EnsembleGraph


def _members(graph: DeployGraph | EnsembleGraph) -> list[DeployGraph]:
    return list(graph.members) if isinstance(graph, EnsembleGraph) else [graph]


def parameters(graph: DeployGraph | EnsembleGraph) -> dict[str, int]:
    """Parameters per part the graph runs: ``backbone`` (the blocks its attach blocks depend on) and each task;
    an ensemble's summed over its members."""
    blocks, heads = 0, dict.fromkeys(graph.tasks, 0)
    for member in _members(graph):
        backbone = member.module.backbone
        used = set().union(*(backbone.depends_on(a) for a in member.attach.values()))
        index = {str(backbone.names.index(b)) for b in used}
        blocks += sum(p.numel() for name, p in backbone.named_parameters() if name.split(".")[1] in index)
        for t in graph.tasks:
            heads[t] += sum(p.numel() for p in member.module.heads[t].parameters())
    return {"backbone": int(blocks), **{t: int(n) for t, n in heads.items()}, "total": int(blocks + sum(heads.values()))}


def macs(graph: DeployGraph | EnsembleGraph) -> dict[str, int]:
    """Multiply-accumulates of one update: the pipeline's resampling product (once, in an ensemble too), the
    backbone, each head (an ensemble's summed over its members)."""
    counts: dict[str, int] = {}
    owner: dict[int, str] = {}
    for member in _members(graph):
        owner.update({id(m): "backbone" for m in member.module.backbone.modules()})
        for t in graph.tasks:
            owner.update({id(m): t for m in member.module.heads[t].modules()})

    def hook(module: nn.Module, _inputs, output) -> None:
        if isinstance(module, nn.Conv1d):
            per_output = module.in_channels // module.groups * module.kernel_size[0]
        elif isinstance(module, nn.Linear):
            per_output = module.in_features
        else:
            return
        part = owner.get(id(module), "other")
        counts[part] = counts.get(part, 0) + int(output.numel() * per_output)

    handles = [m.register_forward_hook(hook) for m in graph.modules() if isinstance(m, (nn.Conv1d, nn.Linear))]
    try:
        with torch.no_grad():
            graph(torch.zeros(1, graph.n_samples, 6))
    finally:
        for h in handles:
            h.remove()
    n, length = graph.window_map_t.shape
    out = {"resampling": int(length * n * 6), **counts}
    out["total"] = int(sum(out.values()))
    return out


#: run in a fresh process: numpy, onnxruntime and exotask's streaming module only
_MEASURE = """
import json, sys, time
import numpy as np
import onnxruntime
from exotask.stream import StreamPredictor


def resident_kib():
    try:
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
    except (OSError, StopIteration, ValueError):
        return None


before = resident_kib()
predictor = StreamPredictor(sys.argv[1])
rng = np.random.default_rng(0)
samples = rng.normal(0, 1, (predictor.window + int(sys.argv[2]), 6)).astype(np.float32)
samples[:, 2] += 9.81
times = []
for i, x in enumerate(samples):
    t0 = time.perf_counter()
    predictor.update(x)
    if i >= predictor.window:
        times.append(time.perf_counter() - t0)
ms = np.array(times) * 1e3
after = resident_kib()
print(json.dumps({"peak_memory_kib": None if before is None or after is None else after - before,
                  "latency_ms": {"p50": round(float(np.percentile(ms, 50)), 4),
                                 "p99": round(float(np.percentile(ms, 99)), 4), "updates": len(times)}}))
"""


def measured_costs(path: Path, updates: int = 300) -> dict[str, Any]:
    """The runtime's peak memory (KiB a fresh process with numpy and onnxruntime imported grows by to load the file
    and stream through it) and the latency of ``StreamPredictor.update`` (one thread), measured in a subprocess so
    the exporting process's training stack counts in neither; empty if the subprocess fails."""
    try:
        done = subprocess.run([sys.executable, "-c", _MEASURE, str(path), str(updates)], capture_output=True,
                              text=True, timeout=300)
        return json.loads(done.stdout.strip().splitlines()[-1]) if done.returncode == 0 else {}
    except (subprocess.SubprocessError, ValueError, IndexError):
        return {}


def describe_costs(graph: DeployGraph | EnsembleGraph) -> dict[str, Any]:
    """The costs that need only the graph (parameters, MACs); file size, memory and latency come after writing."""
    return {"parameters": parameters(graph), "macs_per_update": macs(graph)}
