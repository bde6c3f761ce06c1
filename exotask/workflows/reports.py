"""What a run reports: test metrics as plain JSON, metrics per group of test windows (per terrain, per leg,
per any label column), and how each task's labels came out over the data."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torchmetrics.classification import MulticlassConfusionMatrix

from ..data.windowset import WindowSet
from ..model.module import MultiTaskModule

log = logging.getLogger(__name__)


def scalar_metrics(values: Mapping[str, Any], prefix: str = "test/") -> dict[str, float]:
    """``{"<task>/<metric>": value}`` of the scalar values under ``prefix``, sorted."""
    return {k[len(prefix):]: float(v) for k, v in sorted(values.items())
            if k.startswith(prefix) and getattr(v, "numel", lambda: 1)() == 1}


def matrix_metrics(values: Mapping[str, torch.Tensor], prefix: str = "test/") -> dict[str, list]:
    """``{"<task>/<metric>": nested lists}`` of the non-scalar values (confusion matrices) under ``prefix``."""
    return {k[len(prefix):]: v.tolist() for k, v in sorted(values.items()) if k.startswith(prefix) and v.numel() > 1}


def test_results(module: MultiTaskModule, logged: Mapping[str, Any]) -> tuple[dict[str, float], dict[str, list]]:
    """The scalar test metrics (``logged``: what ``trainer.test`` returned, losses included) and the matrices
    of the module's last test epoch."""
    return scalar_metrics(logged), matrix_metrics(module.epoch_values("test"))


def class_summary(confusion: np.ndarray, class_names: Sequence[str]) -> dict[str, float]:
    """Accuracy, balanced accuracy (mean recall over the classes present) and per-class recall, from counts.
    On a group holding one class these are all that class's recall; macro averages over absent classes (which
    torchmetrics' class-averaged metrics include) would mean nothing there."""
    support = confusion.sum(axis=1)
    present = support > 0
    recall = np.diag(confusion)[present] / support[present]
    return {"accuracy": float(np.trace(confusion) / max(support.sum(), 1)),
            "balanced_accuracy": float(recall.mean()) if recall.size else float("nan"),
            **{f"recall/{class_names[c]}": float(r) for c, r in zip(np.flatnonzero(present), recall)}}


def metrics_by_group(module: MultiTaskModule, windows: WindowSet, end_positions: np.ndarray,
                     groupings: Mapping[str, np.ndarray]) -> dict[str, dict[str, dict[str, float]]]:
    """Each task's test metrics per group, for several groupings of the same ends at once (one prediction pass):
    ``groupings`` maps a name (e.g. ``terrain``) to one group value per end ("" = in no group); every window
    length of an end is scored (:func:`metrics_of_windows`)."""
    end_positions = np.asarray(end_positions, dtype=np.int64)
    return metrics_of_windows(module, windows, windows.windows_of(end_positions),
                              {name: np.repeat(np.asarray(g), windows.n_copies) for name, g in groupings.items()})


def metrics_of_windows(module: MultiTaskModule, windows: WindowSet, idx: np.ndarray,
                       groupings: Mapping[str, np.ndarray], batch_size: int = 512) -> dict[str, dict[str, dict[str, float]]]:
    """Each task's metrics per group of the windows ``idx`` (window indices), for several groupings at once (one
    prediction pass): ``groupings`` maps a name to one group value per window ("" = in no group).

    Regression tasks report their own scalar metrics per group. Classification tasks (``class_names()`` not
    None; outputs are class scores, argmax = class) report accuracy, balanced accuracy over the classes present
    in the group and ``recall/<class>`` per class present, all from one confusion matrix per group; each row
    also says how many windows the group holds (``windows``).
    """
    idx = np.asarray(idx, dtype=np.int64)
    per_window = {name: np.asarray(g) for name, g in groupings.items()}
    names = {n: t.class_names() for n, t in windows.tasks.items()}

    def fresh(n: str) -> dict[str, Any]:
        if names[n] is not None:
            return {"confusion": MulticlassConfusionMatrix(num_classes=len(names[n]))}
        return {k: m for k, m in windows.tasks[n].metrics().items()}

    metrics = {name: {str(v): {n: fresh(n) for n in windows.tasks} for v in sorted(set(g) - {""})}
               for name, g in per_window.items()}
    module.eval()
    with torch.no_grad():
        for i in range(0, idx.size, batch_size):
            b = windows.batch(idx[i : i + batch_size])
            outputs = module(b["x"], list(windows.tasks), b["scale"])
            for name, groups in metrics.items():
                g = per_window[name][i : i + batch_size]
                for value, by_task in groups.items():
                    sel = torch.from_numpy(g == value)
                    for n, ms in by_task.items():
                        v = b["valid"][n] & sel
                        if not v.any():
                            continue
                        out = outputs[n][v].argmax(dim=-1) if names[n] is not None else outputs[n][v]
                        for m in ms.values():
                            m.update(out, b["target"][n][v])
    result: dict[str, dict[str, dict[str, float]]] = {}
    for name, groups in metrics.items():
        result[name] = {}
        for value, by_task in groups.items():
            row: dict[str, float] = {"windows": int((per_window[name] == value).sum())}
            for n, ms in by_task.items():
                if not any(m.update_called for m in ms.values()):
                    continue
                if names[n] is not None:
                    summary = class_summary(ms["confusion"].compute().numpy(), names[n])
                    row.update({f"{n}/{k}": v for k, v in summary.items()})
                    continue
                for k, m in ms.items():
                    out = m.compute()
                    if out.numel() == 1:
                        row[f"{n}/{k}"] = float(out)
            result[name][value] = row
    return result


def grouped_test_metrics(module: MultiTaskModule, windows: WindowSet, end_positions: np.ndarray,
                         group_by: Sequence[str] | None) -> dict[str, Any]:
    """``test_by_<label>`` for every label column in ``group_by`` that the recordings have (None: every label
    column of the recordings), and ``test_by_side`` when the recordings come from more than one leg."""
    end_positions = np.asarray(end_positions, dtype=np.int64)
    if group_by is None:
        group_by = list(dict.fromkeys(k for r in windows.recordings for k in r.labels))
    groupings = {label: windows.label_at_ends(label, end_positions) for label in group_by
                 if any(label in r.labels for r in windows.recordings)}
    sides = np.array([r.side or "" for r in windows.recordings])[windows.end_recording[end_positions]]
    if len(set(sides) - {""}) > 1:
        groupings["side"] = sides
    if not groupings:
        return {}
    return {f"test_by_{k}": v for k, v in metrics_by_group(module, windows, end_positions, groupings).items()}


def label_counts(windows: WindowSet, split) -> dict[str, dict[str, int]]:
    """Per task: labelled samples of the data, and the window ends of each split part labelled for it (each task's
    loss and metrics count only these)."""
    out = {}
    for name, rep in windows.reports.items():
        valid = windows.valid[name][windows.ends]
        out[name] = {"samples": int(rep.valid_samples), "of_samples": int(rep.total_samples),
                     **{f"{p}_ends": int(valid[split.part(p)].sum()) for p in ("train", "val", "test")}}
    return out


def report_labels(windows: WindowSet) -> None:
    """One line per task: how many samples got labels, and which recordings lacked what it needs."""
    for name, rep in windows.reports.items():
        pct = 100 * rep.valid_samples / max(rep.total_samples, 1)
        line = f"Task '{name}': {rep.valid_samples} of {rep.total_samples} samples labelled ({pct:.1f} %)"
        if rep.skipped:
            line += f"; {len(rep.skipped)} recording(s) lack {', '.join(sorted(set(rep.skipped.values())))}"
        log.info(line)
    if windows.too_short:
        log.info(f"Skipped {len(windows.too_short)} recording(s) shorter than one window: {', '.join(windows.too_short)}")
