"""The one place a Lightning ``Trainer`` is made for exotask's workflows (:func:`make_trainer`, from
:class:`TrainerOptions`), and the one place console chatter is quietened: Lightning's and exotask's own messages,
inside a block, never for the whole process.

exotask's messages go through :mod:`logging` (loggers ``exotask.*``, INFO for progress, WARNING for what a user
should know); the program decides where they go (the CLI prints them; a library user configures logging)."""

from __future__ import annotations

import logging
import os
import random
import signal
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, LearningRateMonitor, ModelCheckpoint, RichProgressBar
from lightning.pytorch.loggers import CSVLogger

from ..errors import ConfigError

log = logging.getLogger(__name__)

#: Lightning messages that say nothing to an exotask user (batch-sized loaders, our own checkpoint folder, ...)
_NOISE = (
    ".*does not have many workers.*",
    ".*LeafSpec.*",
    ".*litlogger.*",
    ".*Checkpoint directory .* exists and is not empty.*",
    ".*Experiment logs directory .* exists and is not empty.*",  # a resumed fit: merge_resumed_log keeps the old rows
    ".*but have no `val_dataloader`.*",
    ".*module\\(s\\) in eval mode at the start of training.*",
    ".*Total length of .* across ranks is zero.*",
    ".*when logging on epoch level in distributed setting.*",  # torchmetrics values, synced before they are logged
    ".*callbacks used to create the checkpoint need to be provided.*",  # testing a checkpoint's weights only
)
_LOGGERS = ("lightning.pytorch", "lightning.fabric", "lightning")


@contextmanager
def quiet_lightning() -> Iterator[None]:
    """Within the block: Lightning's info logs and the warnings in :data:`_NOISE` are silenced; the logger
    levels and warning filters are restored afterwards."""
    levels = {name: logging.getLogger(name).level for name in _LOGGERS}
    try:
        with warnings.catch_warnings():
            for pattern in _NOISE:
                warnings.filterwarnings("ignore", message=pattern)
            for name in _LOGGERS:
                logging.getLogger(name).setLevel(logging.WARNING)
            yield
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


@contextmanager
def quiet_messages(name: str = "exotask") -> Iterator[None]:
    """Within the block, exotask's INFO messages (of logger ``name`` and below) are not shown: a sweep of many
    fits reports its own progress, not every epoch of every fit. Warnings still are; the level is restored."""
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)


class AtomicCheckpoint(ModelCheckpoint):
    """Lightning's checkpointing, each file written under a temporary name and renamed into place, so a fit
    killed while saving leaves the previous ``last.ckpt`` whole (resume reads it).

    A checkpoint saved at the end of an epoch is renamed into place when the next epoch starts (or training ends),
    once the loggers have written that epoch's metrics, which Lightning logs after the checkpoint is saved: a fit
    killed in between resumes from the epoch before, and its log on disk always covers the checkpoint it resumes
    from."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.pending: dict[Path, Path] = {}  # final path -> the saved file, not yet in place

    def _save_checkpoint(self, trainer, filepath: str) -> None:
        path = Path(filepath)
        tmp = path.with_name(f".{path.name}.saving")
        super()._save_checkpoint(trainer, str(tmp))
        if trainer.is_global_zero:
            self.pending[path] = tmp
        self._last_checkpoint_saved = filepath

    def publish(self, trainer) -> None:
        """The loggers' metrics written out, then the saved checkpoints renamed into place."""
        if trainer.is_global_zero:
            _flush_loggers(trainer)
            for path, tmp in self.pending.items():
                os.replace(tmp, path)
        self.pending = {}

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self.publish(trainer)

    def on_train_end(self, trainer, pl_module) -> None:
        super().on_train_end(trainer, pl_module)
        self.publish(trainer)


def _flush_loggers(trainer) -> None:
    if trainer.is_global_zero:
        for logger in trainer.loggers:
            logger.save()


class RngState(Callback):
    """The global random states (torch, numpy, Python) in every checkpoint, as plain tensors and numbers
    (loadable with ``weights_only=True``), restored when a resumed fit starts its first epoch: dropout masks and
    loader seeds then continue as in an uninterrupted run. Lightning's checkpoints do not carry them."""

    def __init__(self):
        self._pending: dict | None = None

    def state_dict(self) -> dict:
        kind, keys, pos, has_gauss, gauss = np.random.get_state()
        version, state, py_gauss = random.getstate()
        return {"torch": torch.get_rng_state(), "numpy": {"keys": torch.from_numpy(keys.astype(np.int64)),
                                                           "pos": int(pos), "has_gauss": int(has_gauss),
                                                           "gauss": float(gauss)},
                "python": {"version": int(version), "state": list(state), "gauss": py_gauss}}

    def load_state_dict(self, state_dict: dict) -> None:
        self._pending = state_dict

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        if self._pending is None:
            return
        s, self._pending = self._pending, None
        torch.set_rng_state(s["torch"])
        n = s["numpy"]
        np.random.set_state(("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
        p = s["python"]
        random.setstate((p["version"], tuple(p["state"]), p["gauss"]))


def fit_or_interrupt(trainer: L.Trainer, *args, **kwargs) -> None:
    """``trainer.fit``; a Ctrl-C, which Lightning turns into ``sys.exit(1)`` after its graceful shutdown (and
    then ignores further Ctrl-C), comes back as ``KeyboardInterrupt`` with the usual Ctrl-C handler restored."""
    try:
        trainer.fit(*args, **kwargs)
    except SystemExit:
        if trainer.interrupted:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt from None
        raise


class QuietWorkers(Callback):
    """In the processes ``ddp_spawn`` starts (fresh interpreters, outside :func:`quiet_lightning`'s block):
    the same silencing, for the rest of that worker's life."""

    def setup(self, trainer, pl_module, stage: str) -> None:
        import multiprocessing

        if multiprocessing.parent_process() is not None:
            for pattern in _NOISE:
                warnings.filterwarnings("ignore", message=pattern)
            for name in _LOGGERS:
                logging.getLogger(name).setLevel(logging.WARNING)


class EpochLine(Callback):
    """One message per epoch (for logs and non-interactive terminals)."""

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        m = trainer.callback_metrics
        keys = ["train/loss", "val/loss"] + sorted(k for k in m if k.startswith("val/") and not k.endswith("loss"))
        parts = [f"{k} {float(m[k]):.4g}" for k in keys if k in m]
        log.info(f"epoch {trainer.current_epoch + 1}/{trainer.max_epochs}  " + "  ".join(parts))


#: the loggers ``train.loggers`` can add, and the package each needs (any one of them)
TRACKERS = {"tensorboard": ("tensorboard", "tensorboardX"), "mlflow": ("mlflow",), "wandb": ("wandb",)}


def check_loggers(names: Sequence[str], source: str = "config") -> None:
    """Every logger named can be made here: its package is installed (a one-line error naming the
    ``pip install`` otherwise). Called before any data is read."""
    import importlib.util

    for name in names:
        if not any(importlib.util.find_spec(pkg) is not None for pkg in TRACKERS[name]):
            raise ConfigError(f"{source}: train.loggers: '{name}' needs the {TRACKERS[name][0]} package, which is not"
                              f" installed; pip install {TRACKERS[name][0]} (or drop '{name}')")


def make_loggers(root: Path, names: Sequence[str], run_name: str, hparams: Mapping[str, Any] | None = None) -> list:
    """The CSV log in ``root/logs`` (every run folder has it; its plots read it), then the trackers ``names``."""
    loggers: list = [CSVLogger(root, name="logs", version="")]
    for name in names:
        if name == "tensorboard":
            from lightning.pytorch.loggers import TensorBoardLogger

            logger = TensorBoardLogger(root, name="logs", version="tensorboard", default_hp_metric=False)
        elif name == "mlflow":
            from lightning.pytorch.loggers import MLFlowLogger

            logger = MLFlowLogger(experiment_name="exotask", run_name=run_name,
                                  tracking_uri=os.environ.get("MLFLOW_TRACKING_URI"))
        else:
            from lightning.pytorch.loggers import WandbLogger

            logger = WandbLogger(project=os.environ.get("WANDB_PROJECT", "exotask"), name=run_name, save_dir=str(root))
        if hparams:
            logger.log_hyperparams(dict(hparams))
        loggers.append(logger)
    return loggers


def flat_settings(settings: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"train.lr": 0.001, ...}``: a config as the flat parameters experiment trackers show."""
    flat: dict[str, Any] = {}
    for key, value in settings.items():
        if isinstance(value, Mapping):
            flat.update(flat_settings(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value if isinstance(value, (int, float, str, bool)) or value is None else str(value)
    return flat


@dataclass(frozen=True)
class TrainerOptions:
    """How :func:`make_trainer` makes a trainer.

    ``hardware``: Lightning's ``accelerator``, ``devices``, ``strategy``, ``precision``
    (:meth:`exotask.config.TrainSettings.hardware`; default one CPU). ``monitor``: with a run folder, the
    checkpoint keeps the epoch of the lowest value of this metric (None: the last epoch). ``resumable``: also
    ``last.ckpt`` after every epoch, with the random states (``exotask fit --resume``). ``loggers``: experiment
    trackers beside the CSV log (:func:`make_loggers`; ``hparams`` logged to them, the run named ``run_name``).
    ``callbacks``: more Lightning callbacks. ``progress``: a progress bar."""

    hardware: Mapping[str, Any] = field(default_factory=lambda: {"accelerator": "cpu"})
    progress: bool = False
    monitor: str | None = None
    resumable: bool = False
    loggers: Sequence[str] = ()
    run_name: str = ""
    hparams: Mapping[str, Any] | None = None
    callbacks: Sequence[Callback] = ()


def make_trainer(root: Path | None, epochs: int, options: TrainerOptions = TrainerOptions()
                 ) -> tuple[L.Trainer, ModelCheckpoint | None]:
    """A deterministic trainer for ``epochs`` epochs, made as ``options`` say. With ``root``: a CSV log in
    ``root/logs``, per-epoch learning rates and a ``root/model.ckpt`` checkpoint. Without: no logging or
    checkpointing (evaluation, experiments). The loaders shard themselves under data-parallel strategies
    (:class:`exotask.data.loaders.IndexDataModule`), so Lightning's own sampler replacement stays off."""
    hw = {"accelerator": "cpu", "devices": 1, **options.hardware}
    callbacks: list[Callback] = [QuietWorkers(), EpochLine(), *options.callbacks]
    ckpt = None
    if root is not None:
        ckpt = AtomicCheckpoint(dirpath=root, filename="model", monitor=options.monitor, mode="min", save_top_k=1,
                                save_last=options.resumable, enable_version_counter=False,
                                auto_insert_metric_name=False)
        callbacks += [ckpt, LearningRateMonitor(logging_interval="epoch")]
    if options.resumable:
        callbacks.append(RngState())
    if options.progress:
        callbacks.append(RichProgressBar(leave=False))
    trainer = L.Trainer(
        max_epochs=epochs, **hw, deterministic=True,
        logger=make_loggers(root, options.loggers, options.run_name, options.hparams) if root is not None else False,
        callbacks=callbacks, enable_progress_bar=options.progress, enable_model_summary=False,
        enable_checkpointing=ckpt is not None, num_sanity_val_steps=0, use_distributed_sampler=False,
        log_every_n_steps=1,
    )
    return trainer, ckpt


def save_module(module: L.LightningModule, path: Path) -> None:
    """``module``'s checkpoint at ``path`` as a fit writes it (Lightning's format, through the module's own
    checkpoint hooks) without training it: e.g. a head whose constant error was removed in place."""
    trainer = L.Trainer(accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.strategy.connect(module)
    trainer.save_checkpoint(path)


def test_phase(trainer: L.Trainer, module, datamodule, ckpt_path: str | None = None, spawned: bool = False
               ) -> tuple[dict[str, float], dict[str, list]]:
    """Test ``module`` (the weights of ``ckpt_path`` if given) on ``datamodule``'s test windows; returns the
    scalar test metrics and the matrices (:func:`exotask.workflows.reports.test_results`).

    Under ``ddp`` every process scores its share of the test windows and torchmetrics syncs the metrics. Under
    ``ddp_spawn`` (``spawned``) the training processes end with ``fit`` and their metric states with them, so this
    process scores every test window itself, on one device of the same accelerator."""
    from .reports import test_results

    if spawned:
        trainer = L.Trainer(accelerator=trainer.accelerator, devices=1, deterministic=True, logger=False,
                            enable_progress_bar=False, enable_model_summary=False, enable_checkpointing=False,
                            use_distributed_sampler=False, precision=trainer.precision)
    logged = trainer.test(module, datamodule=datamodule, ckpt_path=ckpt_path, verbose=False)[0]
    results = test_results(module, logged)
    end_data_parallel(trainer)
    return results


def end_data_parallel(trainer: L.Trainer) -> None:
    """After the last collective step of data-parallel training: wait for every process, then leave the process
    group, so that what rank zero computes alone afterwards (reports, plots: torchmetrics objects) does not try
    to sync with processes that have finished."""
    import torch.distributed as dist

    if trainer.world_size > 1 and dist.is_available() and dist.is_initialized():
        trainer.strategy.barrier("exotask-test-done")
        dist.destroy_process_group()


def resume_point(last: Path) -> tuple[int, int]:
    """The epochs finished and the optimiser steps taken when ``last`` (a Lightning checkpoint) was saved."""
    ckpt = torch.load(last, map_location="cpu", weights_only=True)
    return int(ckpt["epoch"]) + 1, int(ckpt["global_step"])


def merge_resumed_log(before: Path, log: Path, epochs: int, steps: int) -> None:
    """The CSV log of a resumed fit: the rows of the interrupted run (``before``) up to its checkpoint (``epochs``
    finished, ``steps`` taken; rows of a partly run epoch are dropped), then the resumed run's (``log``, which
    Lightning started afresh), under one header."""
    import csv

    def rows(path: Path) -> tuple[list[str], list[dict]]:
        if not path.is_file():
            return [], []
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            return list(reader.fieldnames or []), list(reader)

    old_keys, old = rows(before)
    new_keys, new = rows(log)
    kept = [r for r in old if (r.get("epoch") and int(r["epoch"]) < epochs)
            or (not r.get("epoch") and r.get("step") and int(r["step"]) < steps)]
    keys = sorted(set(old_keys) | set(new_keys))
    tmp = log.with_name(f".{log.name}.merging")
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(kept + new)
    os.replace(tmp, log)
    before.unlink(missing_ok=True)
