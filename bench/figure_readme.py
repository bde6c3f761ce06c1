"""The README's picture: predicted and true gait phase and terrain over a few seconds of a walk with a terrain
change, from the per-sample CSV that ``exotask predict`` writes.

    python bench/figure_readme.py PREDICTIONS.csv --start 10 --seconds 14 [--title TEXT] [--out docs/img/readme.png]

The picture in the README: ``exotask predict`` of the model calibrated for HuGaDB person 09 in
``python bench/bench_csv_calibration.py`` (results/csv-calibration), on that person's ``various_09_10`` walk.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TERRAINS = ["level_walking", "stair_ascent", "stair_descent"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("predictions", type=Path)
    ap.add_argument("--start", type=float, default=0.0)
    ap.add_argument("--seconds", type=float, default=14.0)
    ap.add_argument("--title", default="")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "readme.png")
    a = ap.parse_args()
    rows = list(csv.DictReader(a.predictions.open()))
    t = np.array([float(r["t"]) for r in rows])
    keep = (t >= a.start) & (t < a.start + a.seconds)
    num = lambda k: np.array([float(r[k]) if r[k] else np.nan for r in rows])[keep]  # noqa: E731
    code = lambda k: np.array([TERRAINS.index(r[k]) if r[k] in TERRAINS else np.nan for r in rows])[keep]  # noqa: E731
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 4.4), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    tt = t[keep]
    true_phase, pred_phase = num("gait_phase_true"), num("gait_phase")
    for series, style in ((true_phase, dict(color="k", lw=1.6, label="true")),
                          (pred_phase, dict(color="tab:red", lw=1.0, label="predicted"))):
        wrapped = series.copy()
        wrapped[1:][np.abs(np.diff(series)) > 50] = np.nan  # no vertical line where the phase wraps 100 → 0
        ax1.plot(tt, wrapped, **style)
    ax1.set_ylabel("gait phase (%)")
    ax1.set_ylim(-3, 103)
    ax1.legend(loc="upper right", fontsize=8, ncol=2)
    ax2.plot(tt, code("terrain_true"), color="k", lw=3, label="true")
    ax2.plot(tt, code("terrain"), color="tab:red", lw=1.2, label="predicted")
    ax2.set_yticks(range(3), ["level", "stairs up", "stairs down"])
    ax2.set_ylim(-0.4, 2.4)
    ax2.set_xlabel("time (s)")
    ax2.legend(loc="upper right", fontsize=8, ncol=2)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    if a.title:
        ax1.set_title(a.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)
    print(f"Wrote {a.out}")


if __name__ == "__main__":
    main()
