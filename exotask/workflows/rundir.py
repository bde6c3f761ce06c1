"""The one run-folder writer every training command uses: the folder ``--out`` is checked before any slow
work, built in a hidden temporary folder beside it, and renamed into place when complete (an error or a
Ctrl-C leaves nothing). Every run folder holds ``model.ckpt``, ``config.yaml``, ``metrics.json``,
``logs/metrics.csv`` and the plots."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..config import ExotaskConfig, dump_config
from ..data.splits import Split
from ..data.windowset import WindowSet
from ..errors import ConfigError, ExotaskError, Interrupted, OutputError, os_error_line
from ..fileio import atomic_folder, atomic_write_text, check_new_folder
from ..model.module import MultiTaskModule
from . import plots
from .ranks import is_rank_zero

PARTIAL = ".partial"  # suffix of an interrupted fit's folder
RESUME_STATE = "resume.json"  # what it trains (tasks, config)
LAST = "last.ckpt"  # Lightning's checkpoint of its last finished epoch


@contextmanager
def _scratch() -> Iterator[Path]:
    """A private folder, removed afterwards: where a non-zero rank of data-parallel training "writes" (Lightning
    writes the checkpoint and the log from rank zero only, into rank zero's folder)."""
    with tempfile.TemporaryDirectory(prefix="exotask-rank-") as scratch:
        yield Path(scratch)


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
        self.partial = self.out.with_name(self.out.name + PARTIAL)  # an interrupted fit's state, kept to resume

    def interrupted_fit(self) -> dict | None:
        """What the interrupted fit kept in :attr:`partial` (``{"tasks": [...], "config": {...}}``), or None."""
        state = self.partial / RESUME_STATE
        return json.loads(state.read_text()) if state.is_file() else None

    @contextmanager
    def resumable(self, state: Mapping[str, Any]) -> Iterator[tuple[Path, Path | None]]:
        """The folder to fill for a fit that can resume, and the checkpoint to resume from (None: start afresh).

        The folder is :attr:`partial` (``<out>.partial``), named after ``--out`` so that the same command, or
        ``exotask fit --resume <out>``, finds it again; ``state`` (the tasks and the config) is written there
        first. When the block ends without error the resume files are removed and the folder becomes ``out``.
        When it is left by an error, Ctrl-C or a kill after an epoch has finished, ``last.ckpt`` keeps the fit
        resumable and the folder stays (the error says so); before that, it is removed, as if nothing ran."""
        if not is_rank_zero():  # data-parallel training: rank zero owns the folder; the others read the checkpoint
            last = self.partial / LAST
            with _scratch() as scratch:
                yield scratch, last if last.is_file() else None
            return
        kept = self.interrupted_fit()
        if kept is not None and kept != json.loads(json.dumps(state)):
            raise ConfigError(f"{self.partial} holds an interrupted fit of other tasks or settings; resume it with"
                              f" `exotask fit --resume {self.out}`, or remove it to start afresh")
        if kept is None and self.partial.exists():
            shutil.rmtree(self.partial)  # a fit killed before it wrote its state: nothing to resume
        self.partial.mkdir(parents=True, exist_ok=True)
        last = self.partial / LAST
        if kept is None:
            atomic_write_text(self.partial / RESUME_STATE, json.dumps(state, indent=1) + "\n")
        try:
            yield self.partial, last if last.is_file() else None
        except BaseException as exc:
            if not last.is_file():
                shutil.rmtree(self.partial, ignore_errors=True)
                raise
            from .trainer import resume_point

            note = (f"the fit resumes after epoch {resume_point(last)[0]} with `exotask fit --resume {self.out}`"
                    f" ({self.partial} keeps it)")
            if isinstance(exc, KeyboardInterrupt):
                raise Interrupted(f"interrupted; {note}") from None
            if isinstance(exc, OSError):
                raise OutputError(f"{os_error_line(exc)}; {note}") from None
            if isinstance(exc, ExotaskError):
                raise type(exc)(f"{exc}; {note}") from None
            raise
        check_new_folder(self.out)
        for name in (LAST, RESUME_STATE):
            (self.partial / name).unlink(missing_ok=True)
        if self.out.exists():
            self.out.rmdir()
        os.replace(self.partial, self.out)

    @contextmanager
    def writing(self) -> Iterator[Path]:
        """The folder to fill. Under data-parallel training only the rank-zero process writes the run folder;
        the others get a private scratch folder, removed afterwards (Lightning writes the checkpoint and the log
        from rank zero only, into rank zero's folder)."""
        if not is_rank_zero():
            with _scratch() as scratch:
                yield scratch
            return
        with atomic_folder(self.out) as tmp:
            yield tmp

    @staticmethod
    def complete(root: Path, metrics: Mapping[str, Any], config: ExotaskConfig, module: MultiTaskModule,
                 windows: WindowSet, split: Split) -> None:
        """``metrics.json``, ``config.yaml``, loss curves, confusion matrices and predicted-vs-true traces of the
        tasks ``windows`` holds."""
        atomic_write_text(root / "metrics.json", json.dumps(metrics, indent=2) + "\n")
        atomic_write_text(root / "config.yaml", dump_config(config))
        run_plots(root, module, windows, split, metrics.get("matrices", {}))


#: how much of a test recording a run folder's trace plots show
TRACE_SECONDS = 10.0


def run_plots(root: Path, module: MultiTaskModule, windows: WindowSet, split: Split,
              matrices: Mapping[str, list] | None = None) -> None:
    """The plots of a run folder: ``loss.png``, ``<task>_confusion.png`` (classification tasks) and
    ``<task>_trace.png`` (predicted vs true over ~:data:`TRACE_SECONDS` of the test recording with most test
    windows; none without test windows), for the tasks ``windows`` holds."""
    tasks, seconds = windows.tasks, TRACE_SECONDS
    epochs = root / "logs" / "metrics.csv"
    log = plots.read_epoch_log(epochs) if epochs.is_file() else {}
    if any(k.startswith(("train/", "val/")) for k in log):  # nothing trained (a head's offset removed): no curve
        plots.loss_curves(log, root / "loss.png", "loss per epoch")
    for key, matrix in (matrices or {}).items():
        name = key.split("/")[0]
        names = tasks[name].class_names() if name in tasks else None
        if names is not None and key.endswith("confusion"):
            plots.confusion(np.array(matrix), list(names), root / f"{name}_confusion.png", f"{name}: test confusion matrix")
    if not split.test.size:
        return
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
                    plots.Axis(task.outputs, list(names) if names is not None else None))
