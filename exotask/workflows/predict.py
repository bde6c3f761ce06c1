"""``exotask predict``: a trained model on any recordings (no labels or foot contact needed), one CSV per
recording with every task's decoded output at every sample, the labels beside where the recording has them.

Windows are built by the training pipeline itself (:func:`exotask.data.pipeline.build_inputs`), one causal
window of the deployed length (the middle of ``window_seconds``) ending at every sample, and outputs are decoded
by each task's :meth:`~exotask.contracts.task.Task.export_decode`, the function the exported graph runs, so
``exotask predict``, the ONNX file and :class:`exotask.stream.StreamPredictor` agree.
"""

from __future__ import annotations

import csv
import io
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..config import DataSettings
from ..contracts.reader import open_data
from ..contracts.task import Task
from ..data.pipeline import build_inputs, clean_ends
from ..errors import ConfigError
from ..fileio import atomic_folder, check_new_folder
from ..model.checkpoint import LoadedModel, checkpoint_paths, load_members
from ..model.ensemble import EnsembleModule
from ..recordings.recording import Recording
from ..stream import ProbabilitySmoother, switch_rules
from . import plots

log = logging.getLogger(__name__)


def decoded_columns(name: str, task: Task, decoded: np.ndarray, decided: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Output columns of one task from its :meth:`Task.export_decode` values: classification → ``<task>``
    (class name) and ``<task>_p_<class>``; regression → ``<task>`` (one value) or ``<task>_<i>``."""
    names = task.class_names()
    if names is not None:
        cols = {name: np.asarray(names, dtype=object)[decoded.argmax(axis=1) if decided is None else decided]}
        cols.update({f"{name}_p_{c}": decoded[:, i] for i, c in enumerate(names)})
        return cols
    if decoded.ndim == 1:
        return {name: decoded}
    flat = decoded.reshape(decoded.shape[0], -1)
    return {f"{name}_{i}": flat[:, i] for i in range(flat.shape[1])}


def smooth_probabilities(values: np.ndarray, tau: float, rate: float) -> np.ndarray:
    """Class probabilities ``(n, k)`` of consecutive samples through :class:`exotask.stream.ProbabilitySmoother`,
    sample by sample: the code a :class:`~exotask.stream.StreamPredictor` runs."""
    smoother = ProbabilitySmoother(tau, rate, values.shape[1])
    return np.array([smoother.step(v).copy() for v in values]).reshape(values.shape)


def switched_decisions(values: np.ndarray, rule) -> np.ndarray:
    """The class index decided at each of the consecutive samples ``(n, k)`` of class probabilities by one fresh
    :class:`exotask.stream.SwitchRule`, sample by sample: the code a :class:`~exotask.stream.StreamPredictor`
    runs."""
    return np.array([rule.step(v) for v in values], dtype=np.int64)


def predict_recording(loaded: LoadedModel | Sequence[LoadedModel], rec: Recording, tasks: Sequence[str],
                      batch_size: int = 2048, smoothing: dict[str, float] | None = None,
                      switching: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Decoded columns (one value per sample; NaN/None before the first full window and where the window
    touches faulty input) and the mask of samples that have a prediction. ``loaded`` may be several models (an
    ensemble, checked with :func:`~exotask.model.checkpoint.check_ensemble`): each task's raw outputs are then
    joined by the task's :meth:`~exotask.contracts.task.Task.average` before decoding, as in the exported
    ensemble's graph. ``smoothing``: per classification
    task, the time constant (s) of the causal average of its probabilities (as ``StreamPredictor(smoothing=)``).
    ``switching``: per classification task, a minimum dwell in seconds before its decided class changes, or
    ``{"dwell_s": s, "margin": m, "dwell_into": {class: s}}`` (as ``StreamPredictor(switching=)``, after
    smoothing); the probability
    columns stay the model's."""
    members = [loaded] if isinstance(loaded, LoadedModel) else list(loaded)
    module = members[0].module.eval() if len(members) == 1 else EnsembleModule([m.module for m in members])
    known = {t: {"class_names": module.tasks[t].class_names()} for t in tasks}
    rules = switch_rules(switching, known, rec.rate, "the model's tasks to predict")
    pipeline = members[0].pipeline
    span = pipeline.window_samples(rec.rate)
    ends = np.arange(span - 1, rec.n_samples)
    ends = ends[clean_ends(rec.input_valid, ends, span)]
    signal = rec.imu.astype(np.float32)
    parts: dict[str, list[np.ndarray]] = {t: [] for t in tasks}
    with torch.no_grad():
        for i in range(0, ends.size, batch_size):
            e = ends[i : i + batch_size]
            x, scale = build_inputs(signal, e, np.full(e.size, span), pipeline)
            raw = module(torch.from_numpy(x), list(tasks), torch.from_numpy(scale))
            for t in tasks:
                parts[t].append(module.tasks[t].export_decode(raw[t]).numpy())
    has = np.zeros(rec.n_samples, dtype=bool)
    has[ends] = True
    columns: dict[str, np.ndarray] = {}
    for t in tasks:
        values = np.concatenate(parts[t]) if parts[t] else np.zeros((0,) + _trailing(module, t, signal, span, pipeline))
        if t in (smoothing or {}):
            if module.tasks[t].class_names() is None:
                raise ConfigError(f"--smooth: task '{t}' has no classes; smoothing averages class probabilities")
            values = smooth_probabilities(values, smoothing[t], rec.rate)
        decided = switched_decisions(values, rules[t]) if t in rules else None
        for col, v in decoded_columns(t, module.tasks[t], values, decided).items():
            full = np.full(rec.n_samples, None if v.dtype == object else np.nan, dtype=v.dtype)
            full[ends] = v
            columns[col] = full
    return columns, has


def _trailing(module, task: str, signal, span, pipeline) -> tuple[int, ...]:
    """The trailing shape of a task's decoded output (for recordings too short for any window)."""
    x, scale = build_inputs(np.zeros((span, signal.shape[1]), np.float32), np.array([span - 1]), np.array([span]),
                            pipeline)
    with torch.no_grad():
        raw = module(torch.from_numpy(x), [task], torch.from_numpy(scale))[task]
        return tuple(module.tasks[task].export_decode(raw).shape[1:])


def true_columns(loaded: LoadedModel, rec: Recording, tasks: Sequence[str]) -> dict[str, np.ndarray]:
    """``<task>_true`` for every task whose labels the recording can give (empty where unlabelled)."""
    out = {}
    for t in tasks:
        task = loaded.module.tasks[t]
        if not set(task.requires) <= rec.provides():
            continue
        labels = task.labels(rec)
        true = np.asarray(task.decode_target(torch.from_numpy(np.asarray(labels.target))))
        if true.ndim > 1:
            continue
        true = true.astype(object if true.dtype.kind in "OUS" else float)
        true[~np.asarray(labels.valid, dtype=bool)] = None if true.dtype == object else np.nan
        out[f"{t}_true"] = true
    return out


def _cell(v) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return ""
    return f"{v:.6g}" if isinstance(v, (float, np.floating)) else str(v)


def write_csv(path: Path, rec: Recording, columns: dict[str, np.ndarray]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t", "sample", *columns])
    t = np.arange(rec.n_samples) / rec.rate
    cols = [[f"{x:.6f}" for x in t], [str(i) for i in range(rec.n_samples)]]
    cols += [[_cell(v) for v in c.tolist()] for c in columns.values()]
    w.writerows(zip(*cols))
    path.write_text(buf.getvalue(), encoding="utf-8")


def plot_predictions(path: Path, rec: Recording, columns: dict[str, np.ndarray], loaded: LoadedModel,
                     tasks: Sequence[str], seconds: float = 30.0) -> None:
    """Predicted (and, where known, true) outputs of every task over the first ``seconds`` of a recording."""
    n = min(rec.n_samples, int(seconds * rec.rate))
    t = np.arange(n) / rec.rate
    fig, axes = plots.new_figure(11, 2.6 * len(tasks), nrows=len(tasks), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], tasks):
        names = loaded.module.tasks[name].class_names()
        lookup = {c: i for i, c in enumerate(names or [])}

        def series(col):
            v = columns[col][:n]
            return np.array([lookup.get(x, np.nan) if x is not None else np.nan for x in v]) if names else v  # noqa: B023

        if f"{name}_true" in columns:
            ax.plot(t, series(f"{name}_true"), color="k", lw=1.6, label="true")
        if name in columns:
            ax.plot(t, series(name), color="tab:red", lw=1.0, label="predicted")
        if names:
            ax.set_yticks(range(len(names)), names)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time in recording (s)")
    axes[0, 0].set_title(f"{rec.recording_id}: predictions, first {t[-1] if n else 0:.0f} s", fontsize=10)
    plots.save(fig, path)


@dataclass(frozen=True)
class PredictOptions:
    """What ``exotask predict`` writes: the ``tasks`` (None: all the model's), a plot per recording (``plot``),
    per classification task the time constant (s) of the causal average of its probabilities (``smoothing``,
    as ``StreamPredictor(smoothing=)``) and the minimum dwell (s, or ``{"dwell_s", "margin"}``) before its
    decision changes (``switching``, as ``StreamPredictor(switching=)``)."""

    tasks: Sequence[str] | None = None
    plot: bool = False
    smoothing: dict[str, float] = field(default_factory=dict)
    switching: dict[str, Any] = field(default_factory=dict)


def predict(ckpt: str | os.PathLike | Sequence[str | os.PathLike], data: DataSettings, out: str | Path,
            options: PredictOptions = PredictOptions()) -> dict[str, Any]:
    """Write one ``<recording>.csv`` (and with ``options.plot`` a ``<recording>.png``) per recording of ``data``
    (its path, format and reader options) into ``out``. Several checkpoints in ``ckpt``: their ensemble (each
    task's outputs joined by the task's ``average``, as ``exotask export`` joins them)."""
    out = check_new_folder(out)
    members, names = load_members(checkpoint_paths(ckpt), options.tasks)
    loaded = members[0]
    smoothing, plot = options.smoothing, options.plot
    recordings, reader = open_data(data.path, data.format, data.options)
    start = time.perf_counter()
    samples = 0
    with atomic_folder(out) as tmp:
        for rec in recordings:
            columns, _ = predict_recording(members, rec, names, smoothing=smoothing or None,
                                           switching=options.switching or None)
            columns.update(true_columns(loaded, rec, names))
            stem = rec.recording_id.replace("/", "_").replace(":", "_")
            write_csv(tmp / f"{stem}.csv", rec, columns)
            if plot:
                plot_predictions(tmp / f"{stem}.png", rec, columns, loaded, names)
            samples += rec.n_samples
    seconds = time.perf_counter() - start
    log.info(f"Predicted {', '.join(names)} for {len(recordings)} {reader.name} recordings ({samples} samples) in"
             f" {seconds:.1f} s ({samples / max(seconds, 1e-9):.0f} samples/s); window"
             f" {loaded.pipeline.deployed_seconds():g} s")
    return {"recordings": len(recordings), "samples": samples, "seconds": seconds, "tasks": names, "out": str(out)}
