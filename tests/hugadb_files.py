"""HuGaDB files written by hand: raw rows with chosen channels, in the format the HuGaDB reader reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from exotask_plugins.datasets import hugadb
from exotask_plugins.datasets.hugadb import COLUMNS


def write_hugadb(path: Path, rows: np.ndarray, acts=(1,), text_rows=None, opener=open):
    head = ["#Activity\t" + " ".join(hugadb.ACTIVITIES[a] for a in acts), "#ActivityID\t" + " ".join(map(str, acts)),
            "#Date\t10-26-17-47", "\t".join(COLUMNS)]
    body = text_rows if text_rows is not None else ["\t".join(str(int(v)) for v in r) for r in rows]
    with opener(path, "wt") as f:
        f.write("\n".join(head + body) + "\n")
    return path


def rows_with(n=300, act=1, **channels):
    """Raw rows: quiet sensors at 1 g along x, with given columns (name → value or array) set."""
    r = np.zeros((n, len(COLUMNS)), dtype=np.int64)
    for s in hugadb.SENSORS:
        r[:, COLUMNS.index(f"acc_{s}_x")] = 16384
    for name, value in channels.items():
        r[:, COLUMNS.index(name)] = value
    noise = np.random.default_rng(0).integers(-20, 20, size=r.shape)
    noise[:, [COLUMNS.index(c) for c in channels if np.ndim(channels[c]) > 0]] = 0  # given signals stay exact
    r += noise
    r[:, COLUMNS.index("act")] = act
    return r
