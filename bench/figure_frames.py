"""The drawing of the sensor frames in the docs (docs/img/sensor_frames.png): a left leg seen from its left side
with the thigh and foot IMUs, and the axes of HuGaDB's thigh sensor and of the synthetic set's.

    python bench/figure_frames.py [--out docs/img/sensor_frames.png]

The HuGaDB axes are as measured on its recordings (``exotask.recordings.alignment.signature``): a still thigh
reads gravity's reaction along -x, so x points down the thigh; the swing (flexion) axis lies along -y, so y points
to the right leg (medial for the left leg) and z = x × y backwards. The synthetic set's are the generator's own:
x up the thigh, y forward, z to the left. Mounting tilts real sensors by 10-25° from these directions.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def leg(ax, title: str, axes: list[tuple[str, tuple[float, float] | None, str]]) -> None:
    hip, knee, ankle = np.array([0.0, 1.0]), np.array([0.18, 0.52]), np.array([0.05, 0.08])
    heel, toe = ankle + [-0.06, -0.05], ankle + [0.22, -0.06]
    ax.plot(*zip(hip, knee, ankle), color="0.45", lw=10, solid_capstyle="round", zorder=1)
    ax.plot(*zip(heel, ankle, toe, heel), color="0.45", lw=6, solid_joinstyle="round", zorder=1)
    thigh = hip + 0.55 * (knee - hip) + [0.05, 0.02]
    foot = ankle + [0.1, -0.01]
    for at, name in ((thigh, "thigh IMU"), (foot, "foot IMU")):
        ax.add_patch(plt.Rectangle(at - [0.035, 0.03], 0.07, 0.06, color="tab:orange", zorder=3))
        ax.annotate(name, at + [0.06, -0.07], fontsize=9, color="tab:orange")
    for label, direction, note in axes:
        if direction is None:  # an axis along the line of sight
            ax.plot(*thigh, marker="o", ms=13, mfc="none", mec="tab:blue", mew=2, zorder=4)
            ax.annotate(f"{label} ({note})", thigh + [-0.5, -0.36], fontsize=9, color="tab:blue")
            continue
        d = np.array(direction) * 0.2
        ax.annotate("", thigh + d, thigh, arrowprops=dict(arrowstyle="-|>", color="tab:blue", lw=2), zorder=4)
        ax.annotate(f"{label} ({note})", thigh + d * 1.25 + [0.0, 0.01], fontsize=9, color="tab:blue", ha="center",
                    va="center")
    ax.annotate("", (0.55, 0.95), (0.35, 0.95), arrowprops=dict(arrowstyle="-|>", color="0.3"))
    ax.text(0.36, 0.97, "walking direction", fontsize=8, color="0.3")
    ax.set_title(title, fontsize=10)
    ax.set_xlim(-0.55, 0.75)
    ax.set_ylim(-0.05, 1.08)
    ax.set_aspect("equal")
    ax.axis("off")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "sensor_frames.png")
    a = ap.parse_args()
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 4.6))
    down = np.array([0.18, -0.48]) / np.linalg.norm([0.18, -0.48])
    back = np.array([-down[1], down[0]]) * -1
    leg(left, "HuGaDB's thigh sensor (its models' frame)", [
        ("x", tuple(down), "down the thigh"), ("z", tuple(back), "backwards"), ("y", None, "into the page: to the right")])
    leg(right, "the synthetic set's thigh sensor", [
        ("x", tuple(-down), "up the thigh"), ("y", tuple(-back), "forwards"), ("z", None, "out of the page: to the left")])
    fig.suptitle("A left leg seen from its left side; the foot IMU's axes may point anywhere (its events need none)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"Wrote {a.out}")


if __name__ == "__main__":
    main()
