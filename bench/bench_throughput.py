"""Window-pipeline and training throughput of exotask, against a plain PyTorch loop over the same model and data.

    python bench/bench_throughput.py [--epochs 2] [--write docs/benchmarks.md]

Both training paths use the same window set, the same batch loader (windows built per batch), the same
backbone + gait-phase head, Adam and the masked MSE; the Lightning path is exactly what `exotask fit` runs
(MultiTaskModule + Trainer, CSV logging off, no validation), so the ratio is the framework's overhead.
"""

from __future__ import annotations

import argparse
import platform
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import lightning as L
import numpy as np
import torch

from exotask.model.backbone import Backbone, BackboneSpec
from exotask.data.loaders import batch_loader
from exotask.data.windowset import WindowSet
from exotask.model.module import MultiTaskModule
from exotask.workflows.trainer import quiet_lightning
from exotask.recordings.synth import SynthSettings, generate
from exotask.data.pipeline import PipelineSettings
from exotask_plugins.gait_phase import GaitPhaseTask


def pipeline_throughput(ws: WindowSet, batch: int, n_batches: int) -> tuple[float, float]:
    idx = np.random.default_rng(0).permutation(len(ws))[: batch * n_batches]
    ws.batch(idx[:batch])  # warm-up
    tracemalloc.start()
    t = time.perf_counter()
    for i in range(n_batches):
        ws.batch(idx[i * batch : (i + 1) * batch])
    dt = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return batch * n_batches / dt, peak / 2**20


def plain_loop(ws, train_idx, epochs, batch, seed) -> float:
    torch.manual_seed(seed)
    task = GaitPhaseTask()
    backbone = Backbone(BackboneSpec())
    head = task.build_head(backbone.feature_shapes["block9"])
    params = list(backbone.parameters()) + list(head.parameters())
    opt = torch.optim.Adam(params, lr=1e-4)
    loader = batch_loader(ws, train_idx, batch, True, seed)
    backbone.train()
    head.train()
    t = time.perf_counter()
    for _ in range(epochs):
        for b in loader:
            out = head(backbone(b["x"], ["block9"])["block9"])
            valid = b["valid"]["gait_phase"]
            per = ((out - b["target"]["gait_phase"]) ** 2).mean(dim=1)
            loss = (per * valid).sum() / valid.sum().clamp(min=1)
            opt.zero_grad()
            loss.backward()
            opt.step()
    return time.perf_counter() - t


class _Timer(L.Callback):
    def on_train_start(self, trainer, pl_module):
        self.t = time.perf_counter()

    def on_train_end(self, trainer, pl_module):
        self.seconds = time.perf_counter() - self.t


def lightning_loop(ws, train_idx, epochs, batch, seed) -> float:
    L.seed_everything(seed, verbose=False)
    task = GaitPhaseTask()
    module = MultiTaskModule(BackboneSpec(), {"gait_phase": task}, {"gait_phase": "block9"})
    timer = _Timer()
    trainer = L.Trainer(max_epochs=epochs, accelerator="cpu", devices=1, deterministic=True, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                        limit_val_batches=0, num_sanity_val_steps=0, use_distributed_sampler=False, callbacks=[timer])
    trainer.fit(module, train_dataloaders=batch_loader(ws, train_idx, batch, True, seed))
    return timer.seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--train-windows", type=int, default=30000)
    ap.add_argument("--repeats", type=int, default=2, help="alternating runs of each training path; best is kept")
    ap.add_argument("--write", type=Path, default=None, help="write the markdown report here")
    args = ap.parse_args()
    with quiet_lightning():
        run(args)


def run(args) -> None:

    t = time.perf_counter()
    recs = generate(SynthSettings())
    synth_s = time.perf_counter() - t
    t = time.perf_counter()
    ws = WindowSet(recs, {"gait_phase": GaitPhaseTask()}, PipelineSettings())
    index_s = time.perf_counter() - t
    win_per_s, peak_mb = pipeline_throughput(ws, 128, 200)
    full_bytes = len(ws) * 6 * 200 * 4

    train_idx = np.random.default_rng(0).permutation(len(ws))[: args.train_windows]
    plain, light = [], []
    for r in range(args.repeats):
        plain.append(plain_loop(ws, train_idx, args.epochs, 128, r))
        light.append(lightning_loop(ws, train_idx, args.epochs, 128, r))
    n = args.train_windows * args.epochs
    plain_wps, light_wps = n / min(plain), n / min(light)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    cmd = "python bench/bench_throughput.py " + " ".join(sys.argv[1:])
    lines = [
        "# Benchmarks",
        "",
        f"Measured with `{cmd.strip()}` on this project's CI-class machine "
        f"({platform.machine()}, {torch.get_num_threads()} torch threads, torch {torch.__version__}, "
        f"Python {platform.python_version()}), {time.strftime('%Y-%m-%d')}.",
        "",
        "## Window pipeline (default synthetic set, default pipeline: 3 window lengths, 200 records, smoothing 5)",
        "",
        "| what | value |",
        "|---|---|",
        f"| synthetic set generated | {len(recs)} recordings, {sum(r.n_samples for r in recs)} samples in {synth_s:.2f} s |",
        f"| window index built (labels + window ends) | {len(ws)} windows in {index_s:.3f} s |",
        f"| windows built per second (batches of 128, random order) | {win_per_s:,.0f} |",
        f"| peak memory allocated while building batches (tracemalloc) | {peak_mb:.1f} MiB |",
        f"| all windows materialised up front would take | {full_bytes / 2**20:,.0f} MiB |",
        "",
        f"## Training throughput ({args.train_windows} windows × {args.epochs} epochs, batch 128, Adam, best of {args.repeats})",
        "",
        "| path | windows/s | seconds |",
        "|---|---|---|",
        f"| plain PyTorch loop | {plain_wps:,.0f} | {min(plain):.1f} |",
        f"| exotask (MultiTaskModule + Lightning Trainer) | {light_wps:,.0f} | {min(light):.1f} |",
        "",
        f"Framework overhead: exotask takes **{min(light) / min(plain):.3f}×** the time of the plain loop "
        f"({100 * (min(light) / min(plain) - 1):+.1f} %). Peak resident memory of the benchmark process: {rss:.0f} MiB.",
        "",
        "Both paths build their windows in the same per-batch loader, so the difference is the module and Trainer "
        "(masked multi-task loss, metric bookkeeping, logging hooks).",
        "",
    ]
    report = "\n".join(lines)
    print(report)
    if args.write:
        args.write.write_text(report)


if __name__ == "__main__":
    main()
