"""How each subject's thigh sensor sits: mean gravity direction and angular-rate spread, per recording.

    python bench/bench_mounting.py [--data ../shared/data/hugadb] [--write FILE]

For every usable left-side recording of the `walking` and `various` files: the angle between the mean
acceleration (over all its samples) and the sensor's −x axis, HuGaDB's nominal "down" for a thigh, and the
spread (standard deviation along the first principal component) of the angular rate while the thigh moves
(|ω| > 0.5 rad/s). A sensor strapped on differently, or a gyroscope with another gain, stands out from the
other subjects. Per subject: the median over its recordings and the range.
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit, hugadb_arguments  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402


def mounting(imu: np.ndarray) -> tuple[float, float] | None:
    acc, gyro = imu[:, :3].astype(np.float64), imu[:, 3:].astype(np.float64)
    moving = gyro[np.linalg.norm(gyro, axis=1) > 0.5]
    if moving.shape[0] < 50:
        return None
    m = acc.mean(axis=0)
    angle = float(np.degrees(np.arccos(np.clip(-m[0] / np.linalg.norm(m), -1, 1))))
    centred = moving - moving.mean(axis=0)
    spread = float(np.linalg.svd(centred, compute_uv=False)[0] / np.sqrt(centred.shape[0]))
    return angle, spread


def main() -> None:
    args = hugadb_arguments(__doc__)
    t = time.perf_counter()
    recs, _ = open_data(args.data, "hugadb", {"activities": ["walking", "various"]})
    by_subject: dict[str, list] = defaultdict(list)
    for r in recs:
        m = mounting(r.imu)
        if m is not None:
            by_subject[r.subject].append(m)
    lines = [f"Measured with `{command()}` ({sum(map(len, by_subject.values()))} recordings, left thigh).", "",
             "| subject | recordings | mean gravity from −x, ° (median, range) | angular-rate spread, rad/s (median, range) |",
             "|---|---|---|---|"]
    for s, rows in sorted(by_subject.items()):
        a = np.array(rows)
        lines.append(f"| {s} | {len(a)} | {np.median(a[:, 0]):.0f} ({a[:, 0].min():.0f}–{a[:, 0].max():.0f}) |"
                     f" {np.median(a[:, 1]):.2f} ({a[:, 1].min():.2f}–{a[:, 1].max():.2f}) |")
    lines += ["", f"({time.perf_counter() - t:.0f} s)"]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
