"""The one run-folder writer every training command uses: the folder ``--out`` is checked before any slow
work, built in a hidden temporary folder beside it, and renamed into place when complete (an error or a
Ctrl-C leaves nothing). Every run folder holds ``model.ckpt``, ``config.yaml``, ``metrics.json``,
``logs/metrics.csv`` and the plots."""

from __future__ import annotations

import json
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
import torch

from ..config import ExotaskConfig, dump_config
from ..contracts.task import Task
from ..data.splits import Split
from ..data.windowset import WindowSet
from ..fileio import atomic_folder, atomic_write_text, check_new_folder
from ..model.module import MultiTaskModule
from . import plots


@dataclass
class RunResult:
    out: Path
    metrics: dict[str, Any]
    seconds: float


class RunFolder:
    """``RunFolder(out)`` fails at once if ``out`` exists; ``with run.writing() as tmp:`` yields the folder to
    fill; :meth:`complete` writes what every run folder holds besides the checkpoint and the log."""

    def __init__(self, out: str | Path):
        self.out = check_new_folder(out)

    @contextmanager
    def writing(self) -> Iterator[Path]:
        with atomic_folder(self.out) as tmp:
            yield tmp

    @staticmethod
    def complete(root: Path, metrics: Mapping[str, Any], config: ExotaskConfig, module: MultiTaskModule,
                 windows: WindowSet, split: Split, tasks: Mapping[str, Task]) -> None:
        """``metrics.json``, ``config.yaml``, loss curves, confusion matrices and predicted-vs-true traces."""
        atomic_write_text(root / "metrics.json", json.dumps(metrics, indent=2) + "\n")
        atomic_write_text(root / "config.yaml", dump_config(config))
        run_plots(root, module, windows, split, tasks, metrics.get("matrices", {}))


def run_plots(root: Path, module: MultiTaskModule, windows: WindowSet, split: Split, tasks: Mapping[str, Task],
              matrices: Mapping[str, list] | None = None, seconds: float = 10.0) -> None:
    """The plots of a run folder: ``loss.png``, ``<task>_confusion.png`` (classification tasks) and
    ``<task>_trace.png`` (predicted vs true over ~``seconds`` of the test recording with most test windows)."""
    log = plots.read_epoch_log(root / "logs" / "metrics.csv")
    plots.loss_curves(log, root / "loss.png", "loss per epoch")
    for key, matrix in (matrices or {}).items():
        name = key.split("/")[0]
        names = tasks[name].class_names() if name in tasks else None
        if names is not None and key.endswith("confusion"):
            plots.confusion(np.array(matrix), list(names), root / f"{name}_confusion.png", f"{name}: test confusion matrix")
    # ~10 s of one test recording, every window end there (middle window length)
    test_recs = np.unique(windows.end_recording[split.test])
    counts = [(np.sum(windows.end_recording[split.test] == r), r) for r in test_recs]
    rec_i = max(counts)[1]
    rec = windows.recordings[rec_i]
    pos = np.flatnonzero(windows.end_recording == rec_i)
    local = windows.ends[pos] - windows.offsets[rec_i]
    pos = pos[local < local[0] + seconds * rec.rate]
    copy = windows.n_copies // 2
    batch = windows.batch(pos * windows.n_copies + copy)
    module.eval()
    with torch.no_grad():
        outputs = module(batch["x"], list(tasks), batch["scale"])
    t = (windows.ends[pos] - windows.offsets[rec_i]) / rec.rate
    note = {"random": " (random split: neighbouring windows were trained on)",
            "few-shot": " (few-shot split: training windows included)"}.get(split.kind, "")
    for name, task in tasks.items():
        names = task.class_names()
        pred = task.decode(outputs[name])
        true = task.decode_target(batch["target"][name])
        invalid = ~batch["valid"][name].numpy()
        if names is not None:
            lookup = {c: i for i, c in enumerate(names)}
            pred = np.array([lookup[p] for p in pred])
            true = np.array([lookup.get(p, -1) for p in true])
        plots.trace(t, plots.nan_where(true, invalid), pred, root / f"{name}_trace.png",
              f"{name}: {rec.recording_id}, {len(pos)} windows of {windows.pipeline.window_seconds[copy]:g} s{note}",
              task.outputs, list(names) if names is not None else None)
