"""Latency of an exported model on the board it will run on (a Raspberry Pi, a Jetson, a laptop), as JSON, so that
figures from boards can be compared. Needs only numpy, onnxruntime and exotask's streaming module (no torch):

    python bench/bench_device.py --model model.onnx [--updates 5000] [--threads 1] [--out device.json]

It times ``StreamPredictor.update`` on one new sample (the path a control loop runs) and, in alternation in the same
run, a bare ``session.run`` of the same graph on a ready window (the runtime's own floor), after 500 warm-up
updates each; then reports the percentiles (ms), their ratio, the process's peak resident memory, and the board:
machine, processor count, Python, numpy and onnxruntime versions.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np


def percentiles(seconds: list[float]) -> dict[str, float]:
    ms = np.array(seconds) * 1e3
    return {"p50": float(np.percentile(ms, 50)), "p90": float(np.percentile(ms, 90)),
            "p99": float(np.percentile(ms, 99)), "max": float(ms.max()), "mean": float(ms.mean())}


def measure(model: Path, updates: int, threads: int) -> dict:
    import onnxruntime as ort

    from exotask.stream import StreamPredictor

    predictor = StreamPredictor(model, threads=threads)
    rng = np.random.default_rng(0)
    samples = rng.normal(0, 1, (updates + 500, 6)).astype(np.float32)
    samples[:, 2] += 9.81
    window = np.ascontiguousarray(samples[None, : predictor.window])
    names = [o.name for o in predictor.session.get_outputs()]
    for x in samples[:500]:  # warm-up: a full window and the runtime's first runs
        predictor.update(x)
        predictor.session.run(names, {"imu": window})
    wrapped, bare = [], []
    for x in samples[500:]:
        t0 = time.perf_counter()
        predictor.update(x)
        t1 = time.perf_counter()
        predictor.session.run(names, {"imu": window})
        t2 = time.perf_counter()
        wrapped.append(t1 - t0)
        bare.append(t2 - t1)
    stream, floor = percentiles(wrapped), percentiles(bare)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux, bytes on macOS
    return {
        "model": str(model), "window_samples": predictor.window, "rate_hz": predictor.rate,
        "tasks": list(predictor.tasks), "updates": updates, "threads": threads,
        "stream_update_ms": stream, "bare_session_run_ms": floor,
        "p50_ratio": stream["p50"] / floor["p50"],
        "peak_rss_mib": rss / (2**20 if sys.platform == "darwin" else 1024),
        "board": {"machine": platform.machine(), "processor": platform.processor(), "system": platform.platform(),
                  "cpus": __import__("os").cpu_count(), "python": platform.python_version(),
                  "numpy": np.__version__, "onnxruntime": ort.__version__},
        "date": time.strftime("%Y-%m-%d %H:%M"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, required=True, help="an ONNX file written by `exotask export`")
    ap.add_argument("--updates", type=int, default=5000)
    ap.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads")
    ap.add_argument("--out", type=Path, help="write the JSON here too")
    a = ap.parse_args()
    report = measure(a.model, a.updates, a.threads)
    text = json.dumps(report, indent=1)
    print(text)
    if a.out is not None:
        a.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
