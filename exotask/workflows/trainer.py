"""The one place a Lightning ``Trainer`` is made for exotask's workflows, and the one place Lightning's
console chatter is quietened (inside a block, never for the whole process)."""

from __future__ import annotations

import logging
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Sequence

import lightning as L
from lightning.pytorch.callbacks import Callback, LearningRateMonitor, ModelCheckpoint, RichProgressBar
from lightning.pytorch.loggers import CSVLogger

Say = Callable[[str], None]

#: Lightning messages that say nothing to an exotask user (batch-sized loaders, our own checkpoint folder, ...)
_NOISE = (
    ".*does not have many workers.*",
    ".*LeafSpec.*",
    ".*litlogger.*",
    ".*Checkpoint directory .* exists and is not empty.*",
    ".*but have no `val_dataloader`.*",
    ".*module\\(s\\) in eval mode at the start of training.*",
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
                 monitor: str | None = None, keep: str = "last", extra_callbacks: Sequence[Callback] = ()
                 ) -> tuple[L.Trainer, ModelCheckpoint | None]:
    """A deterministic single-device trainer. With ``root``: a CSV log in ``root/logs``, per-epoch learning
    rates and a ``root/model.ckpt`` checkpoint (the best ``monitor`` value with ``keep="best"``, else the last
    epoch). Without: no logging or checkpointing (evaluation, experiments)."""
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
