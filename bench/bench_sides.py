"""Do HuGaDB's left and right IMUs share axes? The evidence behind the reader's ``mirror_right``.

    python bench/bench_sides.py [--data ../shared/data/hugadb] [--write results/hugadb-sides.md]

In walking the two legs make the same movement half a cycle apart. For each walking or various file whose left and right
thigh and foot sensors are both usable, each left channel is correlated with the same right channel at the lag
(within ±1.2 s) of the largest |correlation|, keeping its sign. A channel whose axis points the same way
relative to the leg on both sides correlates positively, a mirrored one negatively: under a reflection across
the sagittal plane the medio-lateral acceleration flips, and the angular rate, a pseudo-vector, flips about the
two other axes while keeping its sign about the medio-lateral one. The table
gives the median over files, read as published (``mirror_right: false``) and as exotask reads them by default.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit, hugadb_arguments  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402
from exotask.recordings.recording import IMU_CHANNELS  # noqa: E402


def lagged_correlation(a: np.ndarray, b: np.ndarray, max_lag: int) -> float:
    """Signed correlation of ``a`` and ``b`` at the lag of the largest |correlation| (|lag| ≤ ``max_lag``)."""
    a = (a - a.mean()) / (a.std() + 1e-12)
    b = (b - b.mean()) / (b.std() + 1e-12)
    n = a.size - 2 * max_lag
    cc = np.array([np.dot(a[max_lag : max_lag + n], b[max_lag + k : max_lag + k + n]) / n
                   for k in range(-max_lag, max_lag + 1)])
    return float(cc[np.argmax(np.abs(cc))])


def correlations(root: Path, mirror: bool) -> dict[str, np.ndarray]:
    recs, _ = open_data(root, "hugadb", {"side": "both", "mirror_right": mirror, "activities": ["walking", "various"]})
    by_session: dict[str, dict] = {}
    for r in recs:
        ok = r.input_valid is None or r.input_valid.all()
        ok &= r.contact_valid is None or r.contact_valid.all()
        if ok:
            by_session.setdefault(r.session_id, {})[r.side] = r
    out: dict[str, list] = {"thigh": [], "foot": []}
    for pair in by_session.values():
        if len(pair) != 2:
            continue
        left, right = pair["left"], pair["right"]
        lag = int(1.2 * left.rate)
        if left.n_samples < 4 * lag:
            continue
        for part, attr in (("thigh", "imu"), ("foot", "foot_imu")):
            a, b = getattr(left, attr), getattr(right, attr)
            out[part].append([lagged_correlation(a[:, c], b[:, c], lag) for c in range(6)])
    return {k: np.array(v) for k, v in out.items()}


def main() -> None:
    args = hugadb_arguments(__doc__)
    t = time.perf_counter()
    raw, mirrored = correlations(args.data, False), correlations(args.data, True)
    lines = [f"Measured with `{command()}`" + " on the walking and various files"
             f" whose four sensors are all usable ({len(raw['thigh'])} files).", "",
             "| sensor | read as | " + " | ".join(IMU_CHANNELS) + " |", "|---|---|" + "---|" * 6]
    for part in ("thigh", "foot"):
        for label, c in (("published", raw[part]), ("mirrored (default)", mirrored[part])):
            lines.append(f"| {part} | {label} | " + " | ".join(f"{v:+.2f}" for v in np.median(c, axis=0)) + " |")
    lines += ["", f"({time.perf_counter() - t:.0f} s)"]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
