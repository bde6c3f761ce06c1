"""Data-parallel training on this machine's CPU cores: one process against two DDP processes, same fit.

    python bench/bench_ddp.py [--epochs 4] [--write results/scaling/ddp.md]

Each row runs `exotask fit --tasks gait_phase` on the built-in synthetic data (configs/gait_phase.yaml, a
window every 3rd sample) as a user would, in a fresh process, one row at a time, and reports the wall time of
the whole command, the training windows per second (epochs × training windows / time of the fit's epochs, from
the run's own log) and the test RMSE. The batch size is per process, so two processes train at twice the global
batch with half the optimiser steps (the RMSE column shows what that costs at a fixed epoch count). Run it on a
quiet machine: any other job on these cores distorts the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROWS = [
    ("1 process, 2 threads", ["--devices", "1"], "2"),
    ("1 process, 1 thread", ["--devices", "1"], "1"),
    ("2 DDP processes, 1 thread each", ["--devices", "2", "--strategy", "ddp"], "1"),
]


def run(extra: list[str], threads: str, epochs: int, root: Path) -> dict:
    out = root / f"run-{len(list(root.iterdir()))}"
    cmd = [sys.executable, "-m", "exotask.cli", "fit", "--config", "configs/gait_phase.yaml", "--tasks", "gait_phase",
           "--epochs", str(epochs), "--out", str(out), *extra]
    env = {**os.environ, "OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(proc.stderr[-2000:])
    metrics = json.loads((out / "metrics.json").read_text())
    return {"wall": wall, "windows": metrics["windows"]["train"], "rmse": metrics["test"]["gait_phase/rmse"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--write", type=Path, default=None, help="also write the markdown table here")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for title, extra, threads in ROWS:
            r = run(extra, threads, args.epochs, Path(tmp))
            rows.append((title, r))
            print(f"{title}: {r['wall']:.1f} s, test RMSE {r['rmse']:.2f} %", flush=True)
    base = rows[0][1]["wall"]
    lines = [f"`python bench/bench_ddp.py --epochs {args.epochs}` on {platform.processor() or platform.machine()},"
             f" {os.cpu_count()} cores, torch threads as given, {time.strftime('%Y-%m-%d')}; `exotask fit --tasks"
             f" gait_phase` on the built-in synthetic data, {args.epochs} epochs, {rows[0][1]['windows']} training"
             " windows per epoch, batch 128 per process.", "",
             "| setup | wall time of the command (s) | training windows / s (whole command) | speed-up vs 1 process, 2 threads | test RMSE % |",
             "|---|---|---|---|---|"]
    for title, r in rows:
        rate = args.epochs * r["windows"] / r["wall"]
        lines.append(f"| {title} | {r['wall']:.1f} | {rate:.0f} | {base / r['wall']:.2f}× | {r['rmse']:.2f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(text)


if __name__ == "__main__":
    main()
