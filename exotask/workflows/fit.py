"""``exotask fit``: train the given tasks jointly from scratch and write a run folder."""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from pathlib import Path

import lightning as L

from ..config import ExotaskConfig
from ..contracts.registry import discover_tasks
from ..data.loaders import WindowDataModule
from ..data.windowset import WindowSet
from ..errors import ConfigError
from ..model.checkpoint import annotate_checkpoint, describe
from ..model.module import MultiTaskModule
from ..model.weighting import build_weighting
from .ranks import is_rank_zero
from .recordings import describe_data, frame_reference, load_recordings
from .reports import grouped_test_metrics, label_counts, report_labels
from .rundir import RunFolder, RunResult
from .tasks import resolve_tasks
from .trainer import (
    TrainerOptions,
    check_loggers,
    fit_or_interrupt,
    flat_settings,
    make_trainer,
    merge_resumed_log,
    quiet_lightning,
    resume_point,
    test_phase,
)

log = logging.getLogger(__name__)


def fit(config: ExotaskConfig, task_names: Sequence[str], out: Path, progress: bool = False) -> RunResult:
    """Train the given tasks jointly from scratch; write the run folder ``out``."""
    start = time.perf_counter()
    run = RunFolder(out)  # an existing --out is an error before any data is read
    state = {"tasks": list(task_names), "config": config.model_dump(mode="json")}  # what a resume must match
    resolved = resolve_tasks(config, task_names, discover_tasks())
    tasks = {n: r.task for n, r in resolved.items()}
    for n, r in resolved.items():  # before any data is read
        config.backbone.check_attach(r.attach, f"task '{n}'")
    check_loggers(config.train.loggers, config.source)
    weighting, weighting_record = build_weighting(config.train.weighting, list(resolved), config.source)
    balance = config.train.balance
    if balance is not None and balance in resolved and resolved[balance].task.class_names() is None:
        raise ConfigError(f"{config.source}: train.balance is '{balance}', a task without classes; name a"
                          f" classification task of this fit or a label column of the data (e.g. terrain)")
    # the saved config lists exactly the tasks this run trains, as resolved (attach blocks, options)
    config = config.model_copy(update={"tasks": {n: r.settings() for n, r in resolved.items()}})
    recordings, data_desc = load_recordings(config.data, config.source)
    if config.data.path is None:
        log.info(f"No --data given: using the {describe_data(data_desc)}. `exotask data synth --out DIR` writes it to"
                 " disk.")
    else:
        log.info(f"Data: {describe_data(data_desc)}")
    windows = WindowSet(recordings, tasks, config.pipeline)
    report_labels(windows)
    if balance is not None and balance not in resolved and not any(balance in r.labels for r in recordings):
        raise ConfigError(f"{config.source}: train.balance is '{balance}', which is neither a classification task of"
                          f" this fit (tasks: {', '.join(resolved)}) nor a label column of the data (columns:"
                          f" {', '.join(sorted({k for r in recordings for k in r.labels})) or 'none'})")
    spec = config.split.spec(config.seed)
    split, _ = spec.make(windows)
    fold = f", fold {spec.fold + 1}/{spec.folds}" if getattr(spec, "folds", None) else ""
    log.info(f"Split '{split.kind}' (seed {config.seed}{fold}):"
             f" {split.train.size} / {split.val.size} / {split.test.size}"
             f" window ends for train / val / test, × {windows.n_copies} window lengths")

    L.seed_everything(config.seed, workers=True, verbose=False)
    # each head's recipe: how `exotask calibrate` trains it further (the config's transfer.head; a head with its own,
    # tasks.<name>.calibration, carries that in its record too)
    records = {n: {**r.record(), "recipe": {**config.transfer.head.model_dump(mode="json"), "attach": r.attach,
                                            "made_by": "fit"}} for n, r in resolved.items()}
    meta = describe(config.model_dump(mode="json"), records, data_desc, spec.record(), weighting_record)
    # the frame the model is trained in, as gravity and swing directions: `exotask data inspect --against` compares
    meta["frame_reference"] = frame_reference(recordings)
    module = MultiTaskModule(config.backbone, tasks, {n: r.attach for n, r in resolved.items()},
                             {n: r.loss_weight for n, r in resolved.items()}, optim=config.train.optim(),
                             description=meta, window_scale={n for n, r in resolved.items() if r.window_scale},
                             weighting=weighting)
    dm = WindowDataModule(windows, split, config.train.batch_size, config.seed, config.train.num_workers, balance,
                          config.train.augment)
    if balance is not None:
        log.info(f"Training windows drawn balanced over the classes of '{balance}' (with replacement)")
    with quiet_lightning(), run.resumable(state) as (tmp, last):
        log_csv = tmp / "logs" / "metrics.csv"
        before = log_csv.with_name("metrics.before-resume.csv")
        if last is not None:
            done, steps = resume_point(last)
            log.info(f"Resuming the interrupted fit after epoch {done}/{config.train.epochs} ({last})")
            if log_csv.is_file() and is_rank_zero():
                os.replace(log_csv, before)  # Lightning's logger starts afresh
        best = split.val.size and config.train.checkpoint == "best"  # the epoch of the lowest val loss, else the last
        trainer, ckpt = make_trainer(tmp, config.train.epochs, TrainerOptions(
            hardware=config.train.hardware(), progress=progress, monitor="val/loss" if best else None,
            resumable=True, loggers=config.train.loggers, run_name=Path(out).name,
            hparams=flat_settings(config.model_dump(mode="json"))))
        fit_or_interrupt(trainer, module, dm, ckpt_path=last, weights_only=True)
        if last is not None and is_rank_zero():
            merge_resumed_log(before, log_csv, done, steps)
        test, matrices = test_phase(trainer, module, dm, ckpt.best_model_path or None,
                                    spawned=config.train.strategy == "ddp_spawn")
        if not is_rank_zero():  # the other processes of data-parallel training: rank zero writes the run folder
            return RunResult(out, {"test": test}, time.perf_counter() - start)
        annotate_checkpoint(tmp / "model.ckpt", test=test)  # the checkpoint carries its own test figures
        metrics = {
            "split": spec.record(),
            "data": data_desc,
            "windows": {p: int(split.part(p).size * windows.n_copies) for p in ("train", "val", "test")},
            "labels": label_counts(windows, split),
            "test_subjects": sorted(set(windows.subjects_of_ends[split.test].tolist())),
            "test": test,
            **grouped_test_metrics(module, windows, split.test, config.report.group_by),
            "matrices": matrices,
        }
        RunFolder.complete(tmp, metrics, config, module, windows, split)
    return RunResult(out, metrics, time.perf_counter() - start)
