"""What the commands do: fit a model, evaluate a checkpoint. The CLI is a thin layer over these functions.

A run folder is written into a hidden temporary folder beside ``out`` and renamed into place when complete,
so a failed or interrupted run leaves nothing half-written.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, LearningRateMonitor, ModelCheckpoint, RichProgressBar
from lightning.pytorch.loggers import CSVLogger

from . import plots
from .checkpoint import describe, instantiate_task, load_model, task_record
from .config import DataSettings, ExotaskConfig, dump_config
from .data import WindowDataModule, WindowSet, batch_loader
from .errors import ConfigError, DataError
from .module import MultiTaskModule
from .recording import Recording
from .registry import TaskRegistry, discover
from .synth import generate
from .task import Task

Say = Callable[[str], None]


def quiet_lightning() -> None:
    for name in ("lightning.pytorch", "lightning.fabric", "lightning"):
        logging.getLogger(name).setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", message=".*does not have many workers.*")
    warnings.filterwarnings("ignore", message=".*LeafSpec.*")
    warnings.filterwarnings("ignore", message=".*litlogger.*")
    warnings.filterwarnings("ignore", message=".*Checkpoint directory .* exists and is not empty.*")
    warnings.filterwarnings("ignore", message=".*but have no `val_dataloader`.*")
    warnings.filterwarnings("ignore", message=".*module\\(s\\) in eval mode at the start of training.*")


def load_recordings(data: DataSettings) -> tuple[list[Recording], dict[str, Any]]:
    """The recordings a data setting names, and a plain description of them for the checkpoint."""
    if data.path is None:
        recs = generate(data.synth)
        desc: dict[str, Any] = {"kind": "synthetic", "synth": data.synth.model_dump(mode="json")}
    else:
        from .dataset import read_data

        path = Path(data.path).expanduser()
        recs, fmt = read_data(path, data.format, data.options)
        desc = {"kind": "path", "path": str(path.resolve()), "format": fmt, "options": dict(data.options)}
    if data.subjects is not None or data.exclude_subjects:
        keep = [r for r in recs if (data.subjects is None or r.subject in data.subjects)
                and r.subject not in data.exclude_subjects]
        if not keep:
            have = sorted({r.subject for r in recs})
            raise DataError(f"no recordings left after the subject filter; subjects in the data: {', '.join(have)}")
        recs = keep
        desc.update(subjects=data.subjects, exclude_subjects=list(data.exclude_subjects))
    desc["recordings"] = len(recs)
    return recs, desc


def recordings_from_desc(desc: dict[str, Any]) -> list[Recording]:
    """The recordings a checkpoint's data description names (synthetic settings or a path)."""
    filters = {"subjects": desc.get("subjects"), "exclude_subjects": desc.get("exclude_subjects", [])}
    if desc["kind"] == "synthetic":
        return load_recordings(DataSettings(synth=desc["synth"], **filters))[0]
    return load_recordings(DataSettings(path=desc["path"], format=desc.get("format"), options=desc.get("options", {}),
                                        **filters))[0]


def describe_data(desc: dict[str, Any]) -> str:
    who = ""
    if desc.get("subjects") is not None or desc.get("exclude_subjects"):
        who = (f", subjects {', '.join(desc['subjects'])}" if desc.get("subjects") is not None
               else f", without subjects {', '.join(desc['exclude_subjects'])}")
    if desc["kind"] == "synthetic":
        s = desc["synth"]
        return (f"built-in synthetic data ({s['subjects']} subjects × {len(s['terrains'])} terrains × "
                f"{len(s['cadences'])} cadences, {s['seconds']:g} s each, {s['rate']:g} Hz, seed {s['seed']}){who}")
    return f"{desc['recordings']} {desc.get('format', 'csv')} recordings from {desc['path']}{who}"


def resolve_tasks(config: ExotaskConfig, names: Sequence[str], registry: TaskRegistry):
    """Task instances, attach blocks and loss weights for the requested task names."""
    if not names:
        raise ConfigError("no task given; use --tasks NAME[,NAME...] (see `exotask tasks`)")
    tasks: dict[str, Task] = {}
    attach: dict[str, str] = {}
    weights: dict[str, float] = {}
    for name in names:
        cls = registry.task_class(name)
        ts = config.tasks.get(name)
        tasks[name] = instantiate_task(registry, name, ts.options if ts else {}, "config")
        attach[name] = (ts.attach if ts and ts.attach else cls.attach)
        weights[name] = ts.loss_weight if ts else 1.0
    return tasks, attach, weights


class EpochLine(Callback):
    """One line per epoch (for logs and non-interactive terminals)."""

    def __init__(self, say: Say):
        self.say = say

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        m = trainer.callback_metrics
        keys = ["train/loss", "val/loss"] + sorted(k for k in m if k.startswith("val/") and not k.endswith("loss"))
        parts = [f"{k} {float(m[k]):.4g}" for k in keys if k in m]
        self.say(f"epoch {trainer.current_epoch + 1}/{trainer.max_epochs}  " + "  ".join(parts))


def make_trainer(root: Path | None, epochs: int, accelerator: str, progress: bool, say: Say,
                 monitor: str | None, keep: str, extra_callbacks: Sequence[Callback] = ()
                 ) -> tuple[L.Trainer, ModelCheckpoint | None]:
    callbacks: list[Callback] = [EpochLine(say), *extra_callbacks]
    ckpt = None
    if root is not None:
        ckpt = ModelCheckpoint(dirpath=root, filename="model", monitor=monitor if keep == "best" else None,
                               mode="min", save_top_k=1, save_last=False, enable_version_counter=False,
                               auto_insert_metric_name=False)
        callbacks += [ckpt, LearningRateMonitor(logging_interval="epoch")]
    if progress:
        callbacks.append(RichProgressBar(leave=False))
    trainer = L.Trainer(
        max_epochs=epochs, accelerator=accelerator, devices=1, deterministic=True,
        logger=CSVLogger(root, name="logs", version="") if root is not None else False,
        callbacks=callbacks, enable_progress_bar=progress, enable_model_summary=False,
        enable_checkpointing=ckpt is not None, num_sanity_val_steps=0, use_distributed_sampler=False,
        log_every_n_steps=1,
    )
    return trainer, ckpt


@dataclass
class RunResult:
    out: Path
    metrics: dict[str, Any]
    seconds: float


def _atomic_run_dir(out: Path) -> Path:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"output folder {out} already exists; choose another --out")
    out.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))


def _finish_run_dir(tmp: Path, out: Path) -> None:
    tmp.chmod(0o755)
    if out.exists():
        out.rmdir()
    os.replace(tmp, out)


def _json_metrics(results: dict[str, float], prefix: str) -> dict[str, float]:
    return {k[len(prefix):]: float(v) for k, v in sorted(results.items()) if k.startswith(prefix)}


def split_record(config: ExotaskConfig) -> dict[str, Any]:
    s = config.split
    rec = {"kind": s.kind, "seed": config.seed, "test_fraction": s.test_fraction, "val_fraction": s.val_fraction}
    if s.folds is not None and s.kind != "random":
        rec.update(folds=s.folds, fold=s.fold)
    return rec


def fit(config: ExotaskConfig, task_names: Sequence[str], out: Path, progress: bool = False,
        say: Say = print) -> RunResult:
    """Train the given tasks jointly from scratch; write the run folder ``out``."""
    quiet_lightning()
    start = time.perf_counter()
    registry = discover()
    tasks, attach, weights = resolve_tasks(config, task_names, registry)
    recordings, data_desc = load_recordings(config.data)
    if config.data.path is None:
        say(f"No --data given: using the {describe_data(data_desc)}. `exotask data synth --out DIR` writes it to disk.")
    else:
        say(f"Data: {describe_data(data_desc)}")
    windows = WindowSet(recordings, tasks, config.pipeline)
    _report_labels(windows, say)
    split = windows.split(config.split.kind, config.split.test_fraction, config.split.val_fraction, config.seed,
                          config.split.folds if config.split.kind != "random" else None, config.split.fold)
    fold = f", fold {config.split.fold + 1}/{config.split.folds}" if split.kind != "random" and config.split.folds else ""
    say(f"Split '{split.kind}' (seed {config.seed}{fold}): {split.train.size} / {split.val.size} / {split.test.size}"
        f" window ends for train / val / test, × {windows.n_copies} window lengths")

    L.seed_everything(config.seed, workers=True, verbose=False)
    task_meta = {n: task_record(n, tasks[n], attach[n], weights[n], registry) for n in tasks}
    meta = describe(config, task_meta, data_desc, split_record(config))
    module = MultiTaskModule(config.backbone, tasks, attach, weights,
                             optim=config.train.optim(),
                             description=meta)
    dm = WindowDataModule(windows, split, config.train.batch_size, config.seed, config.train.num_workers)
    tmp = _atomic_run_dir(out)
    try:
        monitor = "val/loss" if split.val.size else None
        trainer, ckpt = make_trainer(tmp, config.train.epochs, config.train.accelerator, progress, say, monitor,
                                     config.train.checkpoint if monitor else "last")
        trainer.fit(module, dm)
        results = trainer.test(module, dm, ckpt_path=ckpt.best_model_path or None, verbose=False)[0]
        metrics = {
            "split": split_record(config),
            "data": data_desc,
            "windows": {p: int(split.part(p).size * windows.n_copies) for p in ("train", "val", "test")},
            "test_subjects": sorted(set(windows.subjects_of_ends[split.test].tolist())),
            "test": _json_metrics(results, "test/"),
            **grouped_test_metrics(module, windows, split.test),
            "matrices": _test_matrices(module),
        }
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        (tmp / "config.yaml").write_text(dump_config(config))
        _plots(tmp, module, windows, split, tasks, metrics["matrices"])
        _finish_run_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return RunResult(out, metrics, time.perf_counter() - start)


def metrics_by_group(module: MultiTaskModule, windows: WindowSet, end_positions: np.ndarray,
                     groupings: Mapping[str, np.ndarray], batch_size: int = 512) -> dict[str, dict[str, dict[str, float]]]:
    """Each task's scalar test metrics per group, for several groupings of the same ends at once (one prediction
    pass): ``groupings`` maps a name (e.g. ``terrain``) to one group value per end ("" = in no group)."""
    end_positions = np.asarray(end_positions, dtype=np.int64)
    idx = windows.windows_of(end_positions)
    per_window = {name: np.repeat(np.asarray(g), windows.n_copies) for name, g in groupings.items()}
    metrics = {name: {str(v): {n: dict(windows.tasks[n].metrics()) for n in windows.tasks} for v in sorted(set(g) - {""})}
               for name, g in per_window.items()}
    module.eval()
    with torch.no_grad():
        for i in range(0, idx.size, batch_size):
            b = windows.batch(idx[i : i + batch_size])
            outputs = module(b["x"], list(windows.tasks))
            for name, groups in metrics.items():
                g = per_window[name][i : i + batch_size]
                for value, by_task in groups.items():
                    sel = torch.from_numpy(g == value)
                    for n, ms in by_task.items():
                        v = b["valid"][n] & sel
                        if v.any():
                            for m in ms.values():
                                m.update(outputs[n][v], b["target"][n][v])
    out: dict[str, dict[str, dict[str, float]]] = {}
    for name, groups in metrics.items():
        out[name] = {}
        for value, by_task in groups.items():
            row: dict[str, float] = {"windows": int((per_window[name] == value).sum())}
            for n, ms in by_task.items():
                for k, m in ms.items():
                    if getattr(m, "_update_count", 0):
                        result = m.compute()
                        if result.numel() == 1:
                            row[f"{n}/{k}"] = float(result)
            out[name][value] = row
    return out


def grouped_test_metrics(module: MultiTaskModule, windows: WindowSet, end_positions: np.ndarray) -> dict[str, Any]:
    """``test_by_terrain`` (always) and ``test_by_side`` (when the recordings come from more than one leg)."""
    groupings = {"terrain": windows.label_at_ends("terrain", end_positions)}
    sides = np.array([r.side or "" for r in windows.recordings])[windows.end_recording[np.asarray(end_positions, dtype=np.int64)]]
    if len(set(sides) - {""}) > 1:
        groupings["side"] = sides
    return {f"test_by_{k}": v for k, v in metrics_by_group(module, windows, end_positions, groupings).items()}


def _test_matrices(module: MultiTaskModule) -> dict[str, list]:
    return {k[len("test/"):]: v for k, v in sorted(module.matrices.items()) if k.startswith("test/")}


def _report_labels(windows: WindowSet, say: Say) -> None:
    for name, rep in windows.reports.items():
        pct = 100 * rep.valid_samples / max(rep.total_samples, 1)
        line = f"Task '{name}': {rep.valid_samples} of {rep.total_samples} samples labelled ({pct:.1f} %)"
        if rep.skipped:
            line += f"; {len(rep.skipped)} recording(s) lack {', '.join(sorted(set(rep.skipped.values())))}"
        say(line)
    if windows.too_short:
        say(f"Skipped {len(windows.too_short)} recording(s) shorter than one window: {', '.join(windows.too_short)}")


def _plots(root: Path, module: MultiTaskModule, windows: WindowSet, split, tasks: dict[str, Task],
           matrices: dict[str, list] | None = None, seconds: float = 10.0) -> None:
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
    idx = pos * windows.n_copies + copy
    batch = windows.batch(idx)
    module.eval()
    with torch.no_grad():
        outputs = module(batch["x"])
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


def _test_ends(windows: WindowSet, split: dict[str, Any], task: Task | None, name: str | None) -> np.ndarray:
    if split["kind"] == "all":
        return np.arange(windows.ends.size)
    if split["kind"] == "few-shot":
        from .fewshot import fewshot_split

        return fewshot_split(windows, name, list(task.class_names() or []), split)[0].test
    return windows.split(split["kind"], split["test_fraction"], split["val_fraction"], split["seed"],
                         split.get("folds"), split.get("fold", 0)).test


def evaluate(ckpt_path: Path, data_path: str | None = None, progress: bool = False, say: Say = print,
             data_format: str | None = None, data_options: dict | None = None) -> dict[str, Any]:
    """Test metrics of every task of a checkpoint: each on its own test split and data (no ``data_path``: the
    split recorded for it, e.g. the random split of fit or the few-shot split of transfer), or every task on
    every window of new data."""
    quiet_lightning()
    loaded = load_model(ckpt_path)
    meta, module = loaded.meta, loaded.module
    config = loaded.config
    groups: dict[str, tuple[dict, dict, list[str]]] = {}
    for name, rec in meta["tasks"].items():
        if data_path is None:
            data, split = rec.get("data", meta["data"]), rec.get("split", meta["split"])
        else:
            data, split = {"kind": "path", "path": data_path}, {"kind": "all"}
        key = json.dumps([data, split], sort_keys=True)
        groups.setdefault(key, (data, split, []))[2].append(name)
    results: dict[str, float] = {}
    parts = []
    cache: dict[str, list[Recording]] = {}
    for data, split, names in groups.values():
        dkey = json.dumps(data, sort_keys=True)
        if dkey not in cache:
            cache[dkey] = (recordings_from_desc(data) if data_path is None else load_recordings(
                DataSettings(path=data_path, format=data_format, options=data_options or {}))[0])
        recordings = cache[dkey]
        desc = data if data_path is None else {"kind": "path", "path": str(Path(data_path).resolve()),
                                               "format": data_format or "auto", "recordings": len(recordings)}
        usable = [n for n in names if any(set(module.tasks[n].requires) <= r.provides() for r in recordings)]
        for n in sorted(set(names) - set(usable)):
            say(f"Skipping task '{n}': no recording provides {', '.join(sorted(module.tasks[n].requires))}")
        if not usable:
            continue
        names = usable
        windows = WindowSet(recordings, {n: module.tasks[n] for n in names}, loaded.pipeline)
        few = names[0] if split["kind"] == "few-shot" else None
        ends = _test_ends(windows, split, module.tasks.get(few) if few else None, few)
        say(f"Evaluating {', '.join(names)} on {describe_data(desc)}: {split['kind']} split, {ends.size * windows.n_copies} windows")
        loader = batch_loader(windows, windows.windows_of(ends), config.train.batch_size, False, config.seed)
        trainer, _ = make_trainer(None, 1, config.train.accelerator, progress, say, None, "last")
        module.matrices.clear()
        out = trainer.test(module, loader, verbose=False)[0]
        results.update(_json_metrics({k: v for k, v in out.items() if k.split("/")[1] in names}, "test/"))
        parts.append({"tasks": names, "data": desc, "split": split, "windows": int(ends.size * windows.n_copies),
                      "matrices": _test_matrices(module), **grouped_test_metrics(module, windows, ends)})
    if not parts:
        raise DataError("none of the checkpoint's tasks can be evaluated on this data: "
                        + "; ".join(f"'{n}' needs {', '.join(sorted(t.requires))}" for n, t in module.tasks.items()))
    return {"checkpoint": str(ckpt_path), "parts": parts, "test": dict(sorted(results.items()))}
