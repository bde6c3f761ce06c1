"""From recordings to batches: per-task labels and the lazy window set.

Data flows one way: recordings → (task labels, window ends) → batches of windows built on demand.
Only the concatenated raw signal and per-sample targets are kept in memory; a window exists only while its
batch is being assembled (:func:`exotask.data.pipeline.build_inputs`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from ..contracts.checks import plugin_call
from ..contracts.task import Task
from ..errors import DataError
from ..recordings.recording import Recording
from .augment import AugmentSettings, augment_windows, batch_rng
from .pipeline import PipelineSettings, build_inputs, clean_ends
from .splits import Split, make_split


@dataclass
class TaskReport:
    """How one task's labels came out over a recording set."""

    labelled_recordings: int = 0
    skipped: dict[str, str] = field(default_factory=dict)  # recording id → what it lacks
    valid_samples: int = 0
    total_samples: int = 0


def label_recordings(recordings: Sequence[Recording], tasks: Mapping[str, Task]):
    """Per-task targets and masks for every recording. A recording lacking what a task ``requires`` is masked
    for that task (and reported); a task that no recording can serve is an error."""
    labels: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {n: [] for n in tasks}
    reports = {n: TaskReport() for n in tasks}
    for rec in recordings:
        caps = rec.provides()
        for name, task in tasks.items():
            rep = reports[name]
            rep.total_samples += rec.n_samples
            missing = sorted(set(task.requires) - caps)
            if missing:
                rep.skipped[rec.recording_id] = ", ".join(missing)
                labels[name].append((None, np.zeros(rec.n_samples, dtype=bool)))
                continue
            with plugin_call(task, name, "labels", f" on {rec.source}"):
                out = task.labels(rec)
            target, valid = np.asarray(out.target), np.asarray(out.valid, dtype=bool)
            if target.shape[0] != rec.n_samples or valid.shape != (rec.n_samples,):
                raise DataError(
                    f"task '{name}' returned labels of shape {target.shape}/{valid.shape} for {rec.source}"
                    f" with {rec.n_samples} samples (contract: target (n, ...), valid (n,))"
                )
            labels[name].append((target, valid))
            rep.labelled_recordings += 1
            rep.valid_samples += int(valid.sum())
    for name, rep in reports.items():
        if rep.valid_samples == 0:
            lack = sorted(set(rep.skipped.values()))
            why = (f"no recording provides {lack[0]} ({tasks[name].requires_hint})" if len(rep.skipped) == len(recordings)
                   else "its label function marked every sample invalid" + _label_values(tasks[name], recordings))
            raise DataError(f"task '{name}' has no labelled samples in the data: {why}")
    return labels, reports


def _label_values(task: Task, recordings: Sequence[Recording], shown: int = 5) -> str:
    """For a classification task reading label columns: its classes and the values the data holds there, to
    say why no sample was labelled (names the task does not know, or empty columns)."""
    names = task.class_names()
    columns = sorted(r.removeprefix("label:") for r in task.requires if r.startswith("label:"))
    if names is None or not columns:
        return ""
    values = sorted({str(v) for rec in recordings for c in columns if c in rec.labels
                     for v in np.unique(rec.labels[c]) if str(v)})
    held = ", ".join(values[:shown]) + (f" and {len(values) - shown} more" if len(values) > shown else "")
    return (f" (classes: {', '.join(names)}; column {', '.join(f'label_{c}' for c in columns)} holds "
            + (f"only {held})" if values else "no values)"))


class WindowSet:
    """All window ends of a recording set, with per-task targets at each end; windows are built per batch.

    Window ``i`` is end ``i // n_copies`` with window length ``pipeline.window_seconds[i % n_copies]``.
    """

    def __init__(self, recordings: Sequence[Recording], tasks: Mapping[str, Task], pipeline: PipelineSettings):
        if not recordings:
            raise DataError("no recordings to build windows from")
        self.recordings = list(recordings)
        self.tasks = dict(tasks)
        self.pipeline = pipeline
        self.n_copies = len(pipeline.window_seconds)
        too_short = [r for r in self.recordings if r.n_samples <= pipeline.first_end(r.rate)]
        if len(too_short) == len(self.recordings):
            r = too_short[0]
            raise DataError(
                f"{r.source}: {r.n_samples} samples ({r.duration:.2f} s) is shorter than one window"
                f" ({max(pipeline.window_seconds)} s)"
            )
        self.too_short = [r.recording_id for r in too_short]
        labels, self.reports = label_recordings(self.recordings, self.tasks)
        lengths = np.array([r.n_samples for r in self.recordings])
        self.offsets = np.concatenate(([0], np.cumsum(lengths)))
        self.signal = np.concatenate([r.imu for r in self.recordings]).astype(np.float32)
        self.spans = np.stack([pipeline.source_samples(r.rate) for r in self.recordings])  # (R, n_copies)
        self.valid = {n: np.concatenate([v for _, v in labels[n]]) for n in self.tasks}
        self.targets = {n: self._concat_targets(labels[n]) for n in self.tasks}
        ends, recs = [], []
        for i, r in enumerate(self.recordings):
            first = pipeline.first_end(r.rate)
            if r.n_samples <= first:
                continue
            local = np.arange(first, r.n_samples, pipeline.stride)
            g = local + self.offsets[i]
            keep = np.zeros(g.size, dtype=bool)
            for v in self.valid.values():
                keep |= v[g]
            keep &= clean_ends(r.input_valid, local, int(self.spans[i].max()))  # no window touches faulty input
            ends.append(g[keep])
            recs.append(np.full(int(keep.sum()), i, dtype=np.int32))
        self.ends = np.concatenate(ends) if ends else np.zeros(0, dtype=np.int64)
        self.end_recording = np.concatenate(recs) if recs else np.zeros(0, dtype=np.int32)
        if self.ends.size == 0:
            raise DataError("no window ends with a label for any task; check the recordings' labels")

    @staticmethod
    def _concat_targets(parts: list[tuple[np.ndarray | None, np.ndarray]]) -> np.ndarray:
        template = next(t for t, _ in parts if t is not None)
        filled = [t if t is not None else np.zeros((v.size,) + template.shape[1:], template.dtype) for t, v in parts]
        return np.concatenate(filled)

    def __len__(self) -> int:
        return int(self.ends.size * self.n_copies)

    @property
    def subjects_of_ends(self) -> np.ndarray:
        subj = np.array([r.subject for r in self.recordings])
        return subj[self.end_recording]

    def label_column(self, label: str) -> np.ndarray:
        """The recordings' per-sample ``label`` (e.g. terrain; "" where unknown or absent), in the set's global
        sample index."""
        return np.concatenate([r.labels.get(label, np.full(r.n_samples, "")) for r in self.recordings])

    def label_at_ends(self, label: str, end_positions: np.ndarray) -> np.ndarray:
        """The recordings' per-sample ``label`` (e.g. terrain; "" where unknown or absent) at the given ends."""
        return self.label_column(label)[self.ends[np.asarray(end_positions, dtype=np.int64)]]

    def class_codes(self, task: str, windows: np.ndarray) -> np.ndarray:
        """Class index of classification task ``task`` at each of ``windows`` (-1 where it has no label); a name
        that is not a task of the set reads the recordings' label column of that name instead (one code per
        value at the window's end, -1 where it is empty)."""
        if task not in self.tasks:
            values = self.label_at_ends(task, np.asarray(windows, dtype=np.int64) // self.n_copies)
            codes = np.unique(values, return_inverse=True)[1]
            return np.where(values == "", -1, codes.astype(np.int64))
        ends = self.ends[np.asarray(windows, dtype=np.int64) // self.n_copies]
        return np.where(self.valid[task][ends], self.targets[task][ends].astype(np.int64), -1)

    def windows_of(self, end_positions: np.ndarray) -> np.ndarray:
        """Window indices of every copy of the given end positions."""
        end_positions = np.asarray(end_positions, dtype=np.int64)
        return (end_positions[:, None] * self.n_copies + np.arange(self.n_copies)).ravel()

    def split(self, kind: str, test_fraction: float, val_fraction: float, seed: int,
              folds: int | None = None, fold: int = 0, test_subjects: list[str] | None = None,
              val_subjects: list[str] | None = None) -> Split:
        first: dict[str, int] = {}  # a session's group number: the order of its first recording
        sessions = np.array([first.setdefault(r.session_id, len(first)) for r in self.recordings])
        return make_split(kind, self.ends.size, sessions[self.end_recording], self.subjects_of_ends,
                          test_fraction, val_fraction, seed, folds, fold, test_subjects, val_subjects)

    def batch(self, windows: np.ndarray, augment: AugmentSettings | None = None, seed: int = 0) -> dict:
        """Inputs ``x`` (B, 6, length), their ``scale`` (B, 12) and per-task ``target``/``valid`` for window
        indices ``windows``; ``augment``: training windows seen through a randomly turned sensor (drawn from
        ``seed`` and the windows, :func:`exotask.data.augment.batch_rng`)."""
        windows = np.asarray(windows, dtype=np.int64)
        e, copy = np.divmod(windows, self.n_copies)
        ends = self.ends[e]
        spans = self.spans[self.end_recording[e], copy]
        turn = None
        if augment is not None and augment.active:
            rng = batch_rng(seed, windows)
            turn = lambda w: augment_windows(w, augment, rng)  # noqa: E731
        x, scale = build_inputs(self.signal, ends, spans, self.pipeline, turn)
        return {
            "x": torch.from_numpy(x),
            "scale": torch.from_numpy(scale),
            "target": {n: torch.from_numpy(self.targets[n][ends]) for n in self.tasks},
            "valid": {n: torch.from_numpy(self.valid[n][ends]) for n in self.tasks},
            "window": torch.from_numpy(windows),
        }
