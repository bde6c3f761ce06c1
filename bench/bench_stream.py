"""Streaming latency of a deployed model: StreamPredictor (onnxruntime) against the same model in eager torch
and against two single-task models, plus import cost, predict throughput and a HuGaDB deployment check.

    python bench/bench_stream.py [--updates 20000] [--ckpt MODEL] [--hugadb ../shared/data/hugadb
        --hugadb-ckpt runs/hugadb_tc_holdout07/model.ckpt --hugadb-subject 07] [--write docs/results/bench-stream.md]

Every path answers gait phase and terrain for the newest sample from the last window of raw samples held in
a ring buffer, one thread each (onnxruntime intra-op 1, torch.set_num_threads(1)):

- ``onnxruntime``: ``StreamPredictor.update(sample)``, the pipeline, backbone and both heads in one graph;
- ``bare onnxruntime``: ``session.run`` on the same graph with a ready window (the floor under the wrapper);
- ``eager torch``: the training pipeline (numpy) and one pass of the multi-task module (both heads);
- ``eager torch, two models``: a gait-phase model (blocks 1-9 + head) and a terrain model (blocks 1-2 + head),
  each with its own pipeline pass: what a user without a shared backbone would run;
- ``eager torch, module only``: the multi-task module on a prepared window (no pipeline, no decoding), a
  yardstick for comparing machines.

Without ``--ckpt`` the model is trained here on the synthetic default (1 epoch; latency does not depend on the
weights) with the shipped heads' sizes. Paths are timed in alternation, in one process, on a quiet machine: the two
onnxruntime paths in one block (their order swapped every update), then the torch paths in another.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit, phase_error  # noqa: E402

from exotask.config import DataSettings, parse_config  # noqa: E402
from exotask.data.pipeline import build_windows  # noqa: E402
from exotask.deploy.export import export_model  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.model.module import MultiTaskModule  # noqa: E402
from exotask.model.specs import BackboneSpec  # noqa: E402
from exotask.recordings.synth import SynthSettings, generate  # noqa: E402
from exotask.stream import StreamPredictor  # noqa: E402
from exotask.workflows.fit import fit  # noqa: E402
from exotask.workflows.trainer import quiet_lightning  # noqa: E402
from exotask.workflows.transfer import transfer  # noqa: E402


def train_default(tmp: Path) -> Path:
    cfg = parse_config({"pipeline": {"stride": 16}, "train": {"epochs": 1, "lr": 1e-3},
                        "transfer": {"head": {"epochs": 1}, "shots": {"cycles": 3}}})
    with quiet_lightning():
        fit(cfg, ["gait_phase"], tmp / "gpr")
        transfer(tmp / "gpr" / "model.ckpt", "terrain", cfg, tmp / "both")
    return tmp / "both" / "model.ckpt"


class Ring:
    """The ring buffer the eager paths use: the same doubled layout as StreamPredictor's."""

    def __init__(self, n: int):
        self.n, self.buf, self.pos = n, np.zeros((2 * n, 6), np.float32), 0

    def push(self, s: np.ndarray) -> np.ndarray:
        self.buf[self.pos] = s
        self.buf[self.pos + self.n] = s
        self.pos = (self.pos + 1) % self.n
        return self.buf[self.pos : self.pos + self.n]


def single_task(loaded, name: str) -> MultiTaskModule:
    """A one-task model with the blocks the task needs, carrying the combined model's weights."""
    m = loaded.module
    depth = m.backbone.names.index(m.attach[name]) + 1
    spec = BackboneSpec(blocks=list(BackboneSpec.model_validate(loaded.meta["backbone"]).blocks[:depth]))
    single = MultiTaskModule(spec, {name: m.tasks[name]}, {name: m.attach[name]})
    single.backbone.blocks.load_state_dict(m.backbone.blocks[:depth].state_dict())
    single.heads[name].load_state_dict(m.heads[name].state_dict())
    return single.eval()


def latency_paths(ckpt: Path, onnx: Path, updates: int, warmup: int = 500) -> dict[str, np.ndarray]:
    torch.set_num_threads(1)
    loaded = load_model(ckpt)
    module, pipeline = loaded.module.eval(), loaded.pipeline
    predictor = StreamPredictor(onnx, threads=1)
    n = predictor.window
    rec = generate(SynthSettings(subjects=1, terrains=["level_walking"], cadences=[100], seconds=30))[0]
    total = updates + warmup
    stream = np.resize(rec.imu, (total + n, 6)).astype(np.float32)
    span, end = np.array([n]), np.array([n - 1])
    names = list(module.tasks)
    gpr, tc = single_task(loaded, "gait_phase"), single_task(loaded, "terrain")
    session = predictor.session
    feeds_name = [predictor.tasks[t]["outputs"]["decoded"] for t in predictor.tasks]  # the decoded outputs

    def eager(window):
        x = torch.from_numpy(build_windows(window, end, span, pipeline))
        out = module(x, names)
        return {t: module.tasks[t].export_decode(out[t]) for t in names}

    def two_models(window):
        x = torch.from_numpy(build_windows(window, end, span, pipeline))
        a = gpr.tasks["gait_phase"].export_decode(gpr(x)["gait_phase"])
        x2 = torch.from_numpy(build_windows(window, end, span, pipeline))  # its own pipeline pass
        b = tc.tasks["terrain"].export_decode(tc(x2)["terrain"])
        return a, b

    rings = {k: Ring(n) for k in ("bare", "eager", "two")}
    for s in stream[:n]:
        predictor.update(s)
        for r in rings.values():
            r.push(s)
    times = {k: np.zeros(total) for k in ("onnxruntime", "bare onnxruntime", "eager torch", "eager torch, two models",
                                          "eager torch, module only")}
    ready = torch.from_numpy(build_windows(stream[:n], end, span, pipeline))  # a prepared input: the module alone
    clock = time.perf_counter

    def streamed(s):
        predictor.update(s)

    def bare(s):
        session.run(feeds_name, {"imu": rings["bare"].push(s)[None]})

    # the two onnxruntime paths in a block of their own, in alternation, their order swapped every update (the
    # torch paths between them would leave them a cold cache, first-called more than second)
    pair = [("onnxruntime", streamed), ("bare onnxruntime", bare)]
    for i in range(total):
        s = stream[n + i]
        for name, run in pair if i % 2 else pair[::-1]:
            t0 = clock(); run(s); t1 = clock()  # noqa: E702
            times[name][i] = t1 - t0
    with torch.inference_mode():
        for i in range(total):
            s = stream[n + i]
            t0 = clock(); eager(rings["eager"].push(s)); t1 = clock()  # noqa: E702
            times["eager torch"][i] = t1 - t0
            t0 = clock(); two_models(rings["two"].push(s)); t1 = clock()  # noqa: E702
            times["eager torch, two models"][i] = t1 - t0
            t0 = clock(); module(ready, names); t1 = clock()  # noqa: E702
            times["eager torch, module only"][i] = t1 - t0
    return {k: v[warmup:] for k, v in times.items()}


def import_cost(onnx: Path, ckpt: Path) -> dict[str, tuple[float, float]]:
    """Seconds to import and load, and peak resident memory (MiB), in a fresh process each."""
    snippets = {
        "exotask.stream + onnxruntime (run an .onnx file)":
            f"from exotask.stream import StreamPredictor; import numpy as np; p = StreamPredictor({str(onnx)!r});"
            " [p.update(np.ones(6)) for _ in range(200)]",
        "training stack (torch, Lightning, exotask; load the checkpoint)":
            f"import torch, lightning; from exotask.model.checkpoint import load_model; m = load_model({str(ckpt)!r})",
    }
    out = {}
    for name, code in snippets.items():
        # peak resident memory from /proc (ru_maxrss would report the parent's peak after fork + exec)
        prog = ("import time; t = time.perf_counter();" + code + "; s = time.perf_counter() - t;"
                " hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1];"
                " print(s, int(hwm) / 1024)")
        best = None
        for _ in range(3):
            secs, mib = map(float, subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True,
                                                  check=True).stdout.split())
            best = (secs, mib) if best is None or secs < best[0] else best
        out[name] = best
    return out


def hugadb_check(data: Path, ckpt: Path, subject: str, tmp: Path) -> list[str]:
    """Stream every `various` recording of ``subject`` (whom the checkpoint never saw) through the exported model,
    sample by sample; score the streamed outputs against the recordings' labels, beside ``exotask evaluate`` on
    the same recordings."""
    from exotask.contracts.reader import open_data
    from exotask.workflows.evaluate import evaluate
    from exotask.workflows.predict import predict

    loaded = load_model(ckpt)
    onnx = tmp / "hugadb.onnx"
    export_model(ckpt, onnx)
    opts = {"side": "left", "rate_hz": 58.8, "activities": ["various"],
            "corrupted_list": str((data / "corrupted_gyro.csv").resolve())}  # the published list, in any folder
    recs, _ = open_data(data, "hugadb", opts)
    mine = [r for r in recs if r.subject == subject]
    if not mine:
        return [f"No `various` recording of subject {subject} in {data}."]
    folder = tmp / "subject"
    folder.mkdir()
    for r in mine:
        (folder / Path(r.source).name).symlink_to(Path(r.source).resolve())
    predictor = StreamPredictor(onnx)
    gp, tc = loaded.module.tasks["gait_phase"], loaded.module.tasks["terrain"]
    names = tc.class_names()
    d, confusion, updates, t0 = [], np.zeros((len(names), len(names))), 0, time.perf_counter()
    for rec in mine:
        predictor.reset()
        phase_lab, terr_lab = gp.labels(rec), tc.labels(rec)
        true_phase = gp.decode_target(torch.from_numpy(phase_lab.target))
        ok = np.ones(rec.n_samples, bool) if rec.input_valid is None else rec.input_valid
        bad = np.concatenate(([0], np.cumsum(~ok)))
        for i, s in enumerate(rec.imu):
            o = predictor.update(s)
            updates += 1
            if o is None or bad[i + 1] - bad[max(0, i + 1 - predictor.window)]:  # as predict: no faulty input
                continue
            if phase_lab.valid[i]:
                d.append(phase_error(o["gait_phase"], true_phase[i]))
            if terr_lab.valid[i]:
                confusion[terr_lab.target[i], names.index(o["terrain"])] += 1
    stream_s = time.perf_counter() - t0
    d = np.array(d)
    support = confusion.sum(1)
    recall = np.diag(confusion)[support > 0] / support[support > 0]
    ev = evaluate(ckpt, DataSettings(path=str(folder), format="hugadb", options=opts))
    windows = sum(p["windows"] for p in ev["parts"])
    t = time.perf_counter()
    predict(ckpt, DataSettings(path=str(data), format="hugadb", options=opts), tmp / "pred")
    pred_s = time.perf_counter() - t
    n_samples = sum(r.n_samples for r in recs)
    per = ", ".join(f"{c} {100 * confusion[k, k] / support[k]:.1f} %" for k, c in enumerate(names) if support[k])
    return [f"All {len(mine)} `various` recordings of subject {subject} ({sum(r.n_samples for r in mine)} samples,"
            f" {sum(r.duration for r in mine) / 60:.1f} min at 58.8 Hz; subject {subject} is in neither head's training"
            f" data), streamed sample by sample through the model exported from `{ckpt}` (window"
            f" {predictor.window} samples = {loaded.pipeline.deployed_seconds():g} s): {updates} updates in"
            f" {stream_s:.1f} s.", "",
            "| | gait phase RMSE (% of cycle) | terrain accuracy | terrain balanced accuracy | scored |",
            "|---|---|---|---|---|",
            f"| streamed, every labelled sample | {np.sqrt(np.mean(d ** 2)):.2f} | {100 * np.trace(confusion) / support.sum():.1f} % |"
            f" {100 * recall.mean():.1f} % | {d.size} phase / {int(support.sum())} terrain samples |",
            f"| `exotask evaluate --data` on the same recordings (windows of"
            f" {', '.join(map(str, loaded.pipeline.window_seconds))} s, every {loaded.pipeline.stride}th sample) |"
            f" {ev['test']['gait_phase/rmse']:.2f} | {100 * ev['test']['terrain/accuracy']:.1f} % |"
            f" {100 * ev['test']['terrain/balanced_accuracy']:.1f} % | {windows} windows |", "",
            f"Streamed terrain recall per class: {per}.", "",
            f"`exotask predict` on all {len(recs)} `various` recordings of the folder ({n_samples} samples, one window"
            f" per sample, CSV writing included): {pred_s:.1f} s, **{n_samples / pred_s:.0f} samples/s**."]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=20000)
    ap.add_argument("--ckpt", type=Path, default=None, help="model with gait_phase and terrain (default: train one)")
    ap.add_argument("--hugadb", type=Path, default=None, help="HuGaDB folder for the deployment check")
    ap.add_argument("--hugadb-ckpt", type=Path, default=None, help="HuGaDB gait phase + terrain checkpoint")
    ap.add_argument("--hugadb-subject", default="07", help="a subject the HuGaDB checkpoint never saw")
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    if args.hugadb is not None and not args.hugadb.is_dir():
        raise SystemExit(f"HuGaDB not found at {args.hugadb}")
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        ckpt = args.ckpt or train_default(tmp)
        onnx = tmp / "model.onnx"
        meta = export_model(ckpt, onnx)
        times = latency_paths(ckpt, onnx, args.updates)
        cost = import_cost(onnx, ckpt)
        lines = ["# Streaming benchmark", "", f"Command: `{command()}`  ",
                 f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
                 f"{platform.python_version()}, torch {torch.__version__}, onnxruntime "
                 f"{__import__('onnxruntime').__version__}; one thread per path.  ",
                 f"Model: gait phase + terrain on the Table 1 backbone (heads as shipped), input "
                 f"{meta['input']['window_samples']} samples × 6 at {meta['input']['rate_hz']:g} Hz; "
                 f"{args.updates} updates per path after 500 warm-up updates, timed in alternation: the two onnxruntime"
                 " paths in one block (their order swapped every update), the torch paths in another.", "",
                 "| path | p50 ms | p90 ms | p99 ms | mean ms | vs StreamPredictor (p50) |", "|---|---|---|---|---|---|"]
        base = np.percentile(times["onnxruntime"], 50)
        for name, t in times.items():
            q = np.percentile(t, [50, 90, 99]) * 1e3
            lines.append(f"| {name} | {q[0]:.3f} | {q[1]:.3f} | {q[2]:.3f} | {t.mean() * 1e3:.3f} |"
                         f" {np.percentile(t, 50) / base:.2f}× |")
        bare = times["bare onnxruntime"]
        lines += ["", "StreamPredictor.update against the bare call on the same graph:"
                  f" p50 {base / np.percentile(bare, 50):.3f}×,"
                  f" p99 {np.percentile(times['onnxruntime'], 99) / np.percentile(bare, 99):.3f}×."]
        lines += ["", "| what runs | import + load s | peak resident MiB |", "|---|---|---|"]
        lines += [f"| {k} | {s:.2f} | {m:.0f} |" for k, (s, m) in cost.items()]
        if args.hugadb is not None and args.hugadb_ckpt is not None:
            lines += ["", "## HuGaDB: a deployed model on a person it never saw", ""]
            lines += hugadb_check(args.hugadb, args.hugadb_ckpt, args.hugadb_subject, tmp)
    emit(lines, args.write)


if __name__ == "__main__":
    main()
