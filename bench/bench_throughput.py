"""Window-pipeline and training throughput of exotask, against a plain PyTorch loop over the same model and data.

    python bench/bench_throughput.py [--epochs 2] [--write docs/results/benchmarks.md] [--profile]

``--profile`` adds where a training step's time goes (window building, forward, loss, backward, optimiser, and
what Lightning adds: logging and hooks) and the windows per second of ways to make a step cheaper (larger
batches, loading overlapped in a worker process, torch.compile, bfloat16 autocast), all measured in this run.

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
from exotask_plugins.gait_phase import GaitPhaseTask

from exotask.data.augment import AugmentSettings
from exotask.data.loaders import batch_loader
from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from exotask.model.backbone import Backbone, BackboneSpec
from exotask.model.module import MultiTaskModule
from exotask.recordings.synth import SynthSettings, generate
from exotask.workflows.trainer import quiet_lightning


def pipeline_throughput(ws: WindowSet, batch: int, n_batches: int, augment=None) -> tuple[float, float]:
    idx = np.random.default_rng(0).permutation(len(ws))[: batch * n_batches]
    ws.batch(idx[:batch], augment)  # warm-up
    tracemalloc.start()
    t = time.perf_counter()
    for i in range(n_batches):
        ws.batch(idx[i * batch : (i + 1) * batch], augment)
    dt = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return batch * n_batches / dt, peak / 2**20


def plain_model(seed: int):
    """The plain loop's backbone + gait-phase head (training mode) and its Adam, seeded."""
    torch.manual_seed(seed)
    backbone = Backbone(BackboneSpec())
    head = GaitPhaseTask().build_head(backbone.feature_shapes["block9"])
    opt = torch.optim.Adam(list(backbone.parameters()) + list(head.parameters()), lr=1e-4)
    backbone.train(), head.train()
    return backbone, head, opt


def plain_loop(ws, train_idx, epochs, batch, seed, workers: int = 0) -> float:
    """Seconds of a plain PyTorch training loop over ``train_idx`` (windows built in ``workers`` processes)."""
    backbone, head, opt = plain_model(seed)
    loader = batch_loader(ws, train_idx, batch, True, seed, num_workers=workers)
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


def phase_profile(ws, train_idx, batch, steps, seed, compiled: bool = False, autocast: bool = False) -> dict:
    """Seconds per phase of ``steps`` training steps of the backbone + gait-phase head (the plain loop's
    pieces, timed one by one; CPU work is synchronous, so the clock splits them)."""
    backbone, head, opt = plain_model(seed)

    def run(x):
        return head(backbone(x, ["block9"])["block9"])

    fwd = torch.compile(run) if compiled else run
    idx = np.random.default_rng(seed).permutation(train_idx)
    t = dict(windows=0.0, forward=0.0, loss=0.0, backward=0.0, optimiser=0.0)
    warm = 3
    for i in range(steps + warm):
        s = time.perf_counter()
        b = ws.batch(idx[(i * batch) % (idx.size - batch):][:batch])
        x, target, valid = torch.as_tensor(b["x"]), torch.as_tensor(b["target"]["gait_phase"]), torch.as_tensor(b["valid"]["gait_phase"])
        s1 = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
            out = fwd(x)
        s2 = time.perf_counter()
        per = ((out.float() - target) ** 2).mean(dim=1)
        loss = (per * valid).sum() / valid.sum().clamp(min=1)
        s3 = time.perf_counter()
        opt.zero_grad()
        loss.backward()
        s4 = time.perf_counter()
        opt.step()
        s5 = time.perf_counter()
        if i >= warm:
            for k, (a, z) in zip(t, ((s, s1), (s1, s2), (s2, s3), (s3, s4), (s4, s5))):
                t[k] += z - a
    return t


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
    ap.add_argument("--profile", action="store_true", help="also profile a step and measure ways to speed it up")
    ap.add_argument("--steps", type=int, default=60, help="--profile: steps timed per variant")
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
    turned_per_s, _ = pipeline_throughput(ws, 128, 200, AugmentSettings(rotate_deg=25, gain=0.1))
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
        f"| the same with sensor-frame augmentation (train.augment: rotate_deg 25, gain 0.1) | {turned_per_s:,.0f} |",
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
    if args.profile:
        lines += profile_report(ws, train_idx, args, (min(light), n))
    report = "\n".join(lines)
    print(report)
    if args.write:
        args.write.write_text(report)


def profile_report(ws, train_idx, args, lightning: tuple[float, int]) -> list[str]:
    """Where a step's time goes, and the windows per second of cheaper steps, measured in this run."""
    steps = args.steps
    base = phase_profile(ws, train_idx, 128, steps, 0)
    per_step = {k: 1000 * v / steps for k, v in base.items()}
    plain_step = sum(per_step.values())
    light_step = 1000 * lightning[0] / (lightning[1] / 128)
    lines = ["## Where a training step goes (batch 128, backbone + gait-phase head, Adam)", "",
             f"Each phase timed over {steps} steps (after 3 warm-up steps) in a loop of the plain loop's pieces;"
             " Lightning's share is its measured step (training throughput above) minus the plain pieces' sum.", "",
             "| phase | ms per step | share |", "|---|---|---|"]
    total = max(light_step, plain_step)
    for k, v in per_step.items():
        lines.append(f"| {k} | {v:.2f} | {100 * v / total:.0f} % |")
    lines.append(f"| Lightning: hooks, logging, loss bookkeeping | {max(light_step - plain_step, 0):.2f} |"
                 f" {100 * max(light_step - plain_step, 0) / total:.0f} % |")
    lines += ["", "## Ways to a cheaper step, measured side by side (windows per second of training)", "",
              "| variant | windows/s | vs batch 128 |", "|---|---|---|"]
    rows = []

    def wps(t: dict, batch: int) -> float:
        return steps * batch / sum(t.values())  # windows per second over the timed steps

    ref = wps(base, 128)
    rows.append(("batch 128 (the default)", ref))
    for b in (256, 512, 1024):
        n_steps = max(steps * 128 // b, 10)  # about the same windows per variant
        rows.append((f"batch {b}", n_steps * b / sum(phase_profile(ws, train_idx, b, n_steps, 0).values())))
    try:
        rows.append(("batch 128, torch.compile (compile time excluded)",
                     wps(phase_profile(ws, train_idx, 128, steps, 0, compiled=True), 128)))
    except Exception as exc:  # noqa: BLE001 (a compiler missing on the machine is a result, not a crash)
        rows.append((f"batch 128, torch.compile: failed ({type(exc).__name__})", float("nan")))
    rows.append(("batch 128, bfloat16 autocast", wps(phase_profile(ws, train_idx, 128, steps, 0, autocast=True), 128)))
    sub = train_idx[: steps * 128]
    t0 = plain_loop(ws, sub, 1, 128, 0, workers=0)
    t1 = plain_loop(ws, sub, 1, 128, 0, workers=1)
    rows.append(("batch 128, plain loop, windows built in the main process (DataLoader)", sub.size / t0))
    rows.append(("batch 128, plain loop, windows built in 1 worker process (overlapped)", sub.size / t1))
    for name, v in rows:
        lines.append(f"| {name} | {v:,.0f} | {v / ref:.2f}× |" if v == v else f"| {name} | - | - |")
    return lines + [""]


if __name__ == "__main__":
    main()
