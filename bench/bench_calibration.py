"""Terrain for a new user, first look: per-user calibration of the terrain head on one person the backbone never
saw, against the head's training settings (learning rate, epochs, stride) and attach block.

    python bench/bench_calibration.py --ckpt runs/hugadb_gpr_holdout07/model.ckpt --subject 07 [--write FILE]

The backbone (results/hugadb-tc-calibration-07/gpr_holdout07.yaml) was trained on everyone but ``--subject``. For each setting and
seed, ``exotask transfer`` trains a terrain head on K = 5 gait cycles per terrain **of that person** (their
calibration walk) and tests on every other terrain-labelled window of that person, minus windows that overlap a
training cycle. One person only: a first look at what limits the head, not the leave-one-subject-out protocol
the issue asks for.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit  # noqa: E402

from exotask.config import parse_config  # noqa: E402
from exotask.workflows.trainer import quiet_lightning  # noqa: E402
from exotask.workflows.transfer import transfer  # noqa: E402

SETTINGS = [  # name, the head's recipe (transfer.head), train settings, terrain attach block
    ("paper: lr 1e-4, 10 epochs, stride 4, block 2", {"epochs": 10}, {"lr": 1e-4}, "block2"),
    ("lr 1e-3, 10 epochs", {"epochs": 10}, {"lr": 1e-3}, "block2"),
    ("lr 1e-3, 40 epochs", {"epochs": 40}, {"lr": 1e-3}, "block2"),
    ("lr 1e-3, 40 epochs, stride 1", {"epochs": 40, "stride": 1}, {"lr": 1e-3}, "block2"),
    ("lr 1e-3, 40 epochs, stride 1, block 4", {"epochs": 40, "stride": 1}, {"lr": 1e-3}, "block4"),
    ("lr 1e-3, 40 epochs, stride 1, block 9", {"epochs": 40, "stride": 1}, {"lr": 1e-3}, "block9"),
]


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--ckpt", type=Path, required=True)
    ap.add_argument("--subject", default="07")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--settings", default=None, help="which rows of SETTINGS to run, e.g. 0,5 (default: all)")
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    chosen = [SETTINGS[int(i)] for i in args.settings.split(",")] if args.settings else SETTINGS
    data = args.data or Path(__file__).resolve().parents[2] / "shared" / "data" / "hugadb"
    if not data.is_dir():
        raise SystemExit(f"HuGaDB not found at {data}; pass --data")
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, quiet_lightning():
        for name, ts, train, attach in chosen:
            scores = []
            for seed in seeds:
                cfg = parse_config({
                    "seed": seed,
                    "tasks": {"terrain": {"attach": attach, "options": {"hidden": [100]}}},
                    "data": {"path": str(data), "format": "hugadb", "subjects": [args.subject],
                             "options": {"side": "left", "rate_hz": 58.8, "activities": ["walking", "various"]}},
                    "train": {"batch_size": 128, **train},
                    "transfer": {"shots": {"cycles": 5}, "head": ts},
                }, "bench_calibration")
                res = transfer(args.ckpt, "terrain", cfg, Path(tmp) / f"{len(rows)}-{seed}")
                t = res.metrics["test"]
                scores.append((t["terrain/balanced_accuracy"], t["terrain/accuracy"], res.metrics["windows"]["train"]))
            a = np.array(scores)
            rows.append((name, a))
            print(f"{name}: balanced {100 * a[:, 0].mean():.1f} ± {100 * a[:, 0].std(ddof=1):.1f}", flush=True)
    lines = [f"Command: `{command()}` ({(time.perf_counter() - start) / 60:.1f} min). Subject {args.subject}, K = 5"
             f" gait cycles per terrain of that person train the head (seeds {args.seeds}); the rest of that person"
             " tests. Mean ± sample std over seeds.", "",
             "| setting | balanced accuracy % | accuracy % | worst seed (balanced) % | training windows |", "|---|---|---|---|---|"]
    for name, a in rows:
        lines.append(f"| {name} | {100 * a[:, 0].mean():.1f} ± {100 * a[:, 0].std(ddof=1):.1f} |"
                     f" {100 * a[:, 1].mean():.1f} ± {100 * a[:, 1].std(ddof=1):.1f} | {100 * a[:, 0].min():.1f} |"
                     f" {a[:, 2].mean():.0f} |")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
