"""A head on frozen features, trained on features computed once (the fast path of
:func:`exotask.workflows.transfer.train_head`).

When every block a head reads is frozen and keeps its BatchNorm statistics, the attached block's output for a
window never changes during training. Computing it once per training window and training the head on the stored
features gives the same head as running the backbone in every epoch (same batches in the same order; the
backbone's arithmetic is the same) at the cost of one pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import lightning as L
import numpy as np
import torch
from torch.utils.data import Dataset
from torchmetrics import MetricCollection

from ..data.loaders import batches_of  # the batches batch_loader draws, in the same order
from ..data.windowset import WindowSet
from ..model.module import MultiTaskModule, make_optimizers
from .trainer import TrainerOptions, make_trainer


def frozen_for(module: MultiTaskModule, name: str) -> bool:
    """True when no weight of the blocks task ``name`` reads can train (every block up to its attach point is
    frozen). Its features are then fixed only if those blocks also stay in eval mode (``KeepFrozenInEval`` with
    ``bn_fixed``): the caller's part."""
    return all(not any(p.requires_grad for p in block.parameters()) for block in blocks_read(module, name))


def blocks_read(module: MultiTaskModule, name: str) -> list:
    """The backbone blocks whose output the head of task ``name`` depends on (none for a head on the input)."""
    names = module.backbone.names
    return [module.backbone.blocks[names.index(b)] for b in module.backbone.depends_on(module.attach[name])]


class _Features(Dataset):
    """Stored features, scales and targets, indexed by a list of positions (one item = one batch)."""

    def __init__(self, features: torch.Tensor, scale: torch.Tensor, target: torch.Tensor):
        self.features, self.scale, self.target = features, scale, target

    def __len__(self) -> int:
        return int(self.features.shape[0])

    def __getitem__(self, positions):
        idx = torch.as_tensor(np.asarray(positions, dtype=np.int64))
        return self.features[idx], self.scale[idx], self.target[idx]


def attached_features(module: MultiTaskModule, name: str, windows: WindowSet, idx: np.ndarray,
                      batch_size: int = 1024) -> _Features:
    """The attach block's output of task ``name`` for windows ``idx`` (eval mode, no gradients)."""
    attach = module.attach[name]
    feats, scales, targets = [], [], []
    was = module.training
    module.eval()
    with torch.no_grad():
        for i in range(0, idx.size, batch_size):
            b = windows.batch(idx[i : i + batch_size])
            feats.append(module.backbone(b["x"], {attach})[attach])
            scales.append(b["scale"])
            targets.append(b["target"][name])
    module.train(was)
    return _Features(torch.cat(feats), torch.cat(scales), torch.cat(targets))


class _HeadOnFeatures(L.LightningModule):
    """Trains ``module.heads[name]`` (shared, not copied) on stored features with the task's loss; logs what
    the full module logs (``train/<name>/loss``, ``val/<name>/loss`` and the task's metrics)."""

    def __init__(self, module: MultiTaskModule, name: str):
        super().__init__()
        self.head = module.heads[name]
        self.task = module.tasks[name]
        self.name = name
        self.scaled = name in module.window_scale
        self.optim = dict(module.optim)
        self.val_metrics = MetricCollection(dict(self.task.metrics()), prefix=f"val/{name}/")

    def _loss(self, batch, stage: str):
        feats, scale, target = batch
        out = self.head(feats, scale) if self.scaled else self.head(feats)
        loss = self.task.loss(out, target).mean()
        self.log(f"{stage}/{self.name}/loss", loss, on_step=False, on_epoch=True, batch_size=feats.shape[0])
        return out, target, loss

    def training_step(self, batch, batch_idx):
        return self._loss(batch, "train")[2]

    def on_validation_epoch_start(self) -> None:
        self.val_metrics.reset()

    def validation_step(self, batch, batch_idx) -> None:
        out, target, _ = self._loss(batch, "val")
        self.val_metrics.update(out, target)

    def on_validation_epoch_end(self) -> None:
        self.log_dict({k: v for k, v in self.val_metrics.compute().items() if v.numel() == 1})

    def configure_optimizers(self):
        return make_optimizers(self, self.optim)


@dataclass(frozen=True)
class FeatureFit:
    """How :func:`train_head_on_features` trains: ``epochs``, ``batch_size``, ``seed`` (the batches' order, as the
    full module's loaders draw it) and the trainer's ``options`` (hardware, callbacks)."""

    epochs: int
    batch_size: int
    seed: int
    options: TrainerOptions = TrainerOptions()


def train_head_on_features(module: MultiTaskModule, name: str, windows: WindowSet, train_idx: np.ndarray,
                           fit: FeatureFit, curve_idx: np.ndarray | None = None) -> None:
    """Train the head of ``name`` as ``trainer.fit(module)`` would on ``train_idx`` (``frozen_for`` must hold),
    scoring ``curve_idx`` after every epoch as validation."""
    if not frozen_for(module, name):
        raise ValueError(f"the blocks task '{name}' reads are not all frozen; train the whole module instead")
    train = attached_features(module, name, windows, np.asarray(train_idx, dtype=np.int64))
    val = attached_features(module, name, windows, np.asarray(curve_idx, dtype=np.int64)) if curve_idx is not None else None
    L.seed_everything(fit.seed, workers=True, verbose=False)
    trainer, _ = make_trainer(None, fit.epochs, fit.options)
    head = _HeadOnFeatures(module, name)
    trainer.fit(head, train_dataloaders=batches_of(train, fit.batch_size, True, fit.seed),
                val_dataloaders=batches_of(val, fit.batch_size, False, fit.seed) if val is not None else None)
