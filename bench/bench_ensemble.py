"""What an ensemble costs on the robot: one checkpoint exported alone and several exported as one graph
(``exotask export --ckpt A --ckpt B ...``), streamed sample by sample through ``StreamPredictor.update``.

    python bench/bench_ensemble.py --ckpt A.ckpt --ckpt B.ckpt [--ckpt C.ckpt ...] [--updates 20000] [--write FILE.md]

The first checkpoint alone and the ensemble of all are exported to a temporary folder, then timed in alternation
in one process (their order swapped every update), one onnxruntime thread each, on the same random samples; the
report gives latency percentiles, their ratio, and each export's parameters, multiply-accumulates and file size.
Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit  # noqa: E402

from exotask.deploy.export import export_model  # noqa: E402
from exotask.stream import StreamPredictor  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", type=Path, action="append", required=True, help="a member; give two or more")
    ap.add_argument("--updates", type=int, default=20000)
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    if len(args.ckpt) < 2:
        raise SystemExit("give two or more --ckpt (the first is also timed alone)")
    with tempfile.TemporaryDirectory() as tmp:
        one, many = Path(tmp) / "one.onnx", Path(tmp) / "ensemble.onnx"
        metas = {"one model": export_model(args.ckpt[0], one),
                 f"ensemble of {len(args.ckpt)}": export_model(args.ckpt, many)}
        predictors = dict(zip(metas, (StreamPredictor(one), StreamPredictor(many))))
        first = next(iter(predictors.values()))
        rng = np.random.default_rng(0)
        samples = rng.normal(0, 1, (first.window + args.updates, 6)).astype(np.float32)
        samples[:, 2] += 9.81
        times = {name: [] for name in predictors}
        order = list(predictors)
        for i, x in enumerate(samples):
            for name in order if i % 2 == 0 else order[::-1]:
                t0 = time.perf_counter()
                predictors[name].update(x)
                if i >= first.window:
                    times[name].append(time.perf_counter() - t0)
    lines = [f"Measured with `{command()}` ({args.updates} updates each, in alternation; {platform.machine()},"
             f" {platform.python_version()}).", "",
             "| model | parameters | MACs per update | file KiB | p50 ms | p90 ms | p99 ms | p50 vs one model |",
             "|---|---|---|---|---|---|---|---|"]
    base = float(np.percentile(times["one model"], 50))
    for name, meta in metas.items():
        ms = np.array(times[name]) * 1e3
        costs = meta["costs"]
        lines.append(f"| {name} | {costs['parameters']['total']:,} | {costs['macs_per_update']['total']:,} |"
                     f" {costs['file_bytes'] / 1024:.0f} | {np.percentile(ms, 50):.3f} | {np.percentile(ms, 90):.3f} |"
                     f" {np.percentile(ms, 99):.3f} | {np.percentile(ms, 50) / (base * 1e3):.2f}× |")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
