"""PNG plots of a run: loss curves from the CSV log, confusion matrices, predicted vs true outputs over a
stretch of test data.

Figures are built as ``matplotlib.figure.Figure`` objects (matplotlib's advice for libraries): pyplot's global
state and backend are never touched, so exotask can be embedded in any program or notebook.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..fileio import atomic_path


def new_figure(width: float, height: float, ncols: int = 1, nrows: int = 1, **kw):
    """A pyplot-free figure and its axes."""
    fig = Figure(figsize=(width, height))
    return fig, fig.subplots(nrows, ncols, **kw)


def save(fig: Figure, out: Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG to ``out`` atomically."""
    fig.tight_layout()
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return out


def read_epoch_log(path: Path) -> dict[str, dict[int, float]]:
    """``{metric: {epoch: value}}`` from a Lightning CSVLogger ``metrics.csv``."""
    out: dict[str, dict[int, float]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if not row.get("epoch"):
                continue
            epoch = int(float(row["epoch"]))
            for key, value in row.items():
                if key in ("epoch", "step") or value in ("", None):
                    continue
                out.setdefault(key, {})[epoch] = float(value)
    return out


def loss_curves(log: dict[str, dict[int, float]], out: Path, title: str) -> None:
    keys = sorted(k for k in log if k.endswith("loss") and k.split("/")[0] in ("train", "val"))
    if len({k.split("/")[1] for k in keys if k.count("/") == 2}) <= 1:  # one task: its loss is the total
        keys = [k for k in keys if k.count("/") == 1]
    fig, ax = new_figure(7, 4)
    for k in keys:
        ep = sorted(log[k])
        ax.plot([e + 1 for e in ep], [log[k][e] for e in ep], marker="o", ms=3, label=k,
                ls="-" if k.startswith("train") else "--")
    ax.set_xlabel("epoch")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("loss")
    ax.set_yscale("log")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, out)


@dataclass(frozen=True)
class Axis:
    """The value axis of a trace: its ``label`` and, for a class, the class names it steps through."""

    label: str
    class_names: list[str] | None = None


def trace(times: np.ndarray, true: np.ndarray, pred: np.ndarray, out: Path, title: str, axis: Axis) -> None:
    """Predicted vs true over time; gaps where the truth is unknown (NaN)."""
    ylabel, class_names = axis.label, axis.class_names
    fig, ax = new_figure(10, 3.6)
    if class_names is None:
        ax.plot(times, true, color="k", lw=1.6, label="true")
        ax.plot(times, pred, color="tab:red", lw=1.0, label="predicted")
    else:
        ax.step(times, true, where="post", color="k", lw=1.6, label="true")
        ax.step(times, pred, where="post", color="tab:red", lw=1.0, label="predicted")
        ax.set_yticks(range(len(class_names)), class_names)
    ax.set_xlabel("time in recording (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    save(fig, out)


def nan_where(values: np.ndarray, invalid: np.ndarray) -> np.ndarray:
    v = values.astype(float).copy()
    v[invalid] = math.nan
    return v


def confusion(matrix: np.ndarray, names: list[str], out: Path, title: str) -> None:
    """Confusion matrix (rows: true class, columns: predicted), counts and row-normalised shading."""
    m = np.asarray(matrix, dtype=float)
    share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig, ax = new_figure(1.6 + 1.3 * len(names), 1.2 + 1.1 * len(names))
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            ax.text(j, i, f"{int(m[i, j])}\n{100 * share[i, j]:.1f} %", ha="center", va="center", fontsize=8,
                    color="white" if share[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(names)), names, rotation=30, ha="right")
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=10)
    save(fig, out)
