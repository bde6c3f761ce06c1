"""Reader for the annotated foot-IMU walks in ../shared/data/gait-events (a validation set, not a training format).

Each trial: ``<id>_lf.txt.xz`` / ``<id>_rf.txt.xz`` (100 Hz, PacketCounter + acc m/s² + gyro rad/s + mag) and
``<id>.json`` with hand-annotated ``[foot_off, foot_strike]`` pairs per step in PacketCounter units.
"""

from __future__ import annotations

import json
import lzma
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exotask.recordings.gaps import GapReport, regrid

DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "gait-events"


def data_root(path: str | None = None) -> Path:
    root = Path(path or os.environ.get("EXOTASK_GAIT_EVENTS", DEFAULT))
    if not root.is_dir():
        raise SystemExit(f"gait-events data not found at {root}; pass --data or set EXOTASK_GAIT_EVENTS")
    return root


@dataclass
class Foot:
    trial: str
    side: str  # "left" / "right"
    rate: float
    acc: np.ndarray
    gyro: np.ndarray
    first: int  # PacketCounter of sample 0
    gaps: GapReport
    events: np.ndarray  # (steps, 2) foot_off, foot_strike in PacketCounter units
    walk: tuple[int, int]
    uturn: tuple[int, int]

    @property
    def person(self) -> str:
        """The subject of the trial (``<subject>-<trial>``)."""
        return self.trial.split("-")[0]

    def scored(self, x, margin_s: float = 0.2) -> np.ndarray:
        """Which of the times ``x`` (PacketCounter units) are scored: inside the walk, outside the U-turn widened
        by ``margin_s`` on each side."""
        x = np.asarray(x, dtype=float)
        lo, hi = self.walk
        u0, u1 = self.uturn
        m = margin_s * self.rate  # annotations are in PacketCounter units, at the recorded rate
        return (x >= lo) & (x <= hi) & ~((x >= u0 - m) & (x <= u1 + m))


def people(feet) -> list[str]:
    """The people of the foot recordings, in numeric order."""
    return sorted({f.person for f in feet}, key=lambda x: (len(x), x))


def read_foot(path: Path) -> tuple[float, np.ndarray, np.ndarray]:
    with lzma.open(path, "rt") as f:
        first = f.readline()
        rate = float(first.split(":")[1].split()[0])
        header = f.readline().split()
        data = np.loadtxt(f, dtype=np.float64)
    return rate, header, data


def trials(root: Path):
    for meta_path in sorted(root.glob("*.json"), key=lambda p: [int(x) for x in p.stem.split("-")]):
        meta = json.loads(meta_path.read_text())
        for side, key in (("left", "lf"), ("right", "rf")):
            rate, header, data = read_foot(root / f"{meta_path.stem}_{key}.txt.xz")
            cols = {h: i for i, h in enumerate(header)}
            values = data[:, [cols[c] for c in ("Acc_X", "Acc_Y", "Acc_Z", "Gyr_X", "Gyr_Y", "Gyr_Z")]]
            grid, report = regrid(data[:, cols["PacketCounter"]].astype(np.int64), values, max_fill=int(0.2 * rate),
                                  source=str(meta_path.stem))
            yield Foot(meta_path.stem, side, rate, grid[:, :3], grid[:, 3:], report.first, report,
                       np.array(meta[f"{side.capitalize()}FootEvents"], dtype=np.int64),
                       tuple(meta["TrialBoundaries"]), tuple(meta["UTurnBoundaries"]))
