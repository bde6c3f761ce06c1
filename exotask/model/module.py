"""One LightningModule for any set of tasks: a shared backbone, one head per task at its attach block.

Losses are masked per sample (a sample counts only for the tasks it has labels for), averaged per task and
multiplied by the task's ``loss_weight``; in training a loss-weighting strategy
(:class:`~exotask.contracts.weighting.LossWeighting`, ``train.weighting``) combines them, in validation and
test they are summed (so ``val/loss`` is comparable across strategies and epochs). A task's loss is logged only
for batches that hold labels of it. Metrics are torchmetrics
collections per task, logged as ``<stage>/<task>/<metric>``; they are reset when a val/test epoch starts, so
after ``trainer.test`` :meth:`MultiTaskModule.epoch_values` gives every value of that epoch, matrices too.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import lightning as L
import torch
from torch import nn
from torchmetrics import MetricCollection

from ..contracts.checks import plugin_call
from ..contracts.task import Task
from ..contracts.weighting import LossWeighting
from .backbone import Backbone, BackboneSpec
from .scale import WindowScaleHead


class MultiTaskModule(L.LightningModule):
    """Backbone + heads keyed by task name.

    Args:
        backbone: the backbone spec.
        tasks: task instances by name.
        attach: attach block per task name.
        loss_weights: weight per task name (missing = 1).
        window_scale: task names whose head also reads each window's per-channel minimum and maximum
            (:class:`~exotask.model.scale.WindowScaleHead`; ``forward`` then needs ``scale``).
        optim: ``{"optimizer": "adam"|"adamw"|"sgd", "lr": float, "weight_decay": float,
            "schedule": "constant"|"cosine"}`` (cosine: decay to 0 over the run's steps).
        description: the self-description stored in every checkpoint under ``"exotask"``.
        weighting: combines the tasks' training losses (its parameters train with the model and are in the
            state dict); tasks it was not built for (a head added by transfer) are added to its result.
            None: the plain sum.
    """

    def __init__(self, backbone: BackboneSpec, tasks: Mapping[str, Task], attach: Mapping[str, str],
                 loss_weights: Mapping[str, float] | None = None, optim: Mapping[str, Any] | None = None,
                 description: Mapping[str, Any] | None = None, window_scale: set[str] | frozenset[str] = frozenset(),
                 weighting: LossWeighting | None = None):
        super().__init__()
        self.weighting = weighting
        self.backbone = Backbone(backbone)
        self.tasks = dict(tasks)
        self.attach = {n: attach[n] for n in self.tasks}
        self.window_scale = {n for n in self.tasks if n in window_scale}
        shapes = {n: self.backbone.check_attach(self.attach[n], f"task '{n}'") for n in self.tasks}
        self.heads = nn.ModuleDict({n: self._head(n, t, shapes[n]) for n, t in self.tasks.items()})
        self.loss_weights = {n: float((loss_weights or {}).get(n, 1.0)) for n in self.tasks}
        self.optim = dict(optim or {"optimizer": "adam", "lr": 1e-4, "weight_decay": 0.0})
        self.description = dict(description or {})
        self.val_metrics = self._metrics("val")
        self.test_metrics = self._metrics("test")
        self._epoch_values: dict[str, dict[str, torch.Tensor]] = {}  # the last val / test epoch's metric values

    def _metrics(self, stage: str) -> nn.ModuleDict:
        return nn.ModuleDict({
            n: MetricCollection(dict(t.metrics()), prefix=f"{stage}/{n}/") for n, t in self.tasks.items()
        })

    def _head(self, name: str, task: Task, shape: tuple[int, int]) -> nn.Module:
        if name in self.window_scale:
            return WindowScaleHead(task.build_head, shape, 2 * self.backbone.spec.in_channels)
        return task.build_head(shape)

    def add_task(self, name: str, task: Task, attach: str, loss_weight: float = 1.0, window_scale: bool = False) -> None:
        """Attach a new head (used by transfer); its metrics are created alongside."""
        shape = self.backbone.check_attach(attach, f"task '{name}'")
        self.tasks[name] = task
        self.attach[name] = attach
        self.loss_weights[name] = float(loss_weight)
        if window_scale:
            self.window_scale.add(name)
        self.heads[name] = self._head(name, task, shape)
        for stage, md in (("val", self.val_metrics), ("test", self.test_metrics)):
            md[name] = MetricCollection(dict(task.metrics()), prefix=f"{stage}/{name}/")

    def remove_task(self, name: str) -> None:
        """Drop a task's head and metrics (``transfer --replace``)."""
        for d in (self.tasks, self.attach, self.loss_weights):
            d.pop(name)
        self.window_scale.discard(name)
        del self.heads[name]
        del self.val_metrics[name]
        del self.test_metrics[name]

    def forward(self, x: torch.Tensor, tasks: list[str] | None = None,
                scale: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Raw head outputs of ``tasks`` (default: all) for windows ``x`` ``(B, C, length)``; ``scale``
        ``(B, 2C)`` (:func:`exotask.data.pipeline.build_inputs`) is needed by heads with ``window_scale``."""
        names = list(self.tasks) if tasks is None else tasks
        feats = self.backbone(x, {self.attach[n] for n in names})
        out = {}
        for n in names:
            if n in self.window_scale:
                if scale is None:
                    raise ValueError(f"task '{n}' reads the window scale (window_scale); pass scale=")
                out[n] = self.heads[n](feats[self.attach[n]], scale)
            else:
                out[n] = self.heads[n](feats[self.attach[n]])
        return out

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        """Masked, weighted sum of the losses of the tasks the batch has targets for."""
        names = [n for n in self.tasks if n in batch["target"]]
        outputs = self(batch["x"], names, batch.get("scale"))
        size = batch["x"].shape[0]
        distributed = self._world() > 1
        weighted: dict[str, torch.Tensor] = {}
        for name in names:
            task = self.tasks[name]
            out, target, valid = outputs[name], batch["target"][name], batch["valid"][name]
            with plugin_call(task, name, "loss"):
                per_sample = task.loss(out, target)
            n_valid = int(valid.sum())
            if n_valid == 0:  # no labels of this task here: no loss, nothing logged (a 0 would bias the epoch mean)
                if distributed:  # every process logs every key (their sync is collective): a 0 weighing nothing
                    self.log(f"{stage}/{name}/loss", per_sample.sum() * 0.0, on_step=False, on_epoch=True,
                             batch_size=0, sync_dist=True)
                continue
            loss = (per_sample * valid).sum() / n_valid
            weighted[name] = self.loss_weights[name] * loss
            # under data-parallel training the epoch value is the weighted mean over every process's windows
            self.log(f"{stage}/{name}/loss", loss, on_step=False, on_epoch=True, batch_size=n_valid,
                     sync_dist=distributed)
            if stage != "train":
                coll = (self.val_metrics if stage == "val" else self.test_metrics)[name]
                coll.update(out[valid], target[valid])
        if not weighted:  # no labels of any task in the batch: a zero that still backpropagates
            total = sum(o.sum() for o in outputs.values()) * 0.0
        elif stage == "train":
            total = self.combine(weighted)
            if distributed:  # DDP needs a gradient for every trainable parameter: heads without labels give 0
                total = total + sum(o.sum() for n, o in outputs.items() if n not in weighted) * 0.0
        else:
            total = torch.stack(list(weighted.values())).sum()
        self.log(f"{stage}/loss", total, on_step=False, on_epoch=True, prog_bar=True, batch_size=size,
                 sync_dist=distributed)
        return total

    def _world(self) -> int:
        """How many processes train this module together (1 outside a trainer)."""
        trainer = self._trainer
        return trainer.world_size if trainer is not None else 1

    def combine(self, losses: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The training loss from the tasks' weighted losses: the weighting strategy over the tasks it knows,
        plus the others."""
        known = {n: l for n, l in losses.items() if self.weighting is not None and n in self.weighting.task_names}
        parts = [self.weighting(known)] if known else []
        parts += [l for n, l in losses.items() if n not in known]
        return torch.stack(parts).sum()

    def epoch_values(self, stage: str) -> dict[str, torch.Tensor]:
        """Every metric value (``<stage>/<task>/<metric>``, scalars and matrices) of the last ``val`` or
        ``test`` epoch, for the tasks that had labelled samples in it (computed once, at the epoch's end)."""
        return dict(self._epoch_values.get(stage, {}))

    def _compute_epoch(self, stage: str) -> dict[str, torch.Tensor]:
        """The epoch's metric values; under data-parallel training torchmetrics syncs them across processes,
        and a task counts as labelled when any process saw labels of it (each decision is the same everywhere,
        so every process joins the same syncs)."""
        metrics = self.val_metrics if stage == "val" else self.test_metrics
        names = list(metrics)
        seen = torch.tensor([any(m.update_called for m in metrics[n].values()) for n in names], dtype=torch.int32,
                            device=self.device)
        if self._world() > 1 and names:
            seen = self.trainer.strategy.reduce(seen, reduce_op="sum")
        values: dict[str, torch.Tensor] = {}
        for name, labelled in zip(names, seen.tolist()):
            if labelled:
                values.update(metrics[name].compute())
        return values

    def _log_scalars(self, stage: str) -> None:
        self._epoch_values[stage] = self._compute_epoch(stage)
        self.log_dict({k: v for k, v in self._epoch_values[stage].items() if v.numel() == 1}, prog_bar=False,
                      sync_dist=False)  # torchmetrics has synced them

    @staticmethod
    def _reset(metrics: nn.ModuleDict) -> None:
        for coll in metrics.values():
            coll.reset()

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def on_train_epoch_end(self) -> None:
        if self.weighting is not None:
            self.weighting.on_train_epoch_end()
            for name, w in self.weighting.weights().items():
                self.log(f"train/{name}/weight", float(w), on_step=False, on_epoch=True)

    def on_validation_epoch_start(self) -> None:
        self._reset(self.val_metrics)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "val")

    def on_validation_epoch_end(self) -> None:
        self._log_scalars("val")

    def on_test_epoch_start(self) -> None:
        self._reset(self.test_metrics)

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "test")

    def on_test_epoch_end(self) -> None:
        self._log_scalars("test")

    def configure_optimizers(self):
        return make_optimizers(self, self.optim)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["exotask"] = self.description


def make_optimizers(module: L.LightningModule, optim: Mapping[str, Any]):
    """What ``configure_optimizers`` returns for the trainable parameters of ``module`` under the settings
    ``optim`` (see :class:`MultiTaskModule`); the cosine schedule spans the trainer's steps."""
    params = [p for p in module.parameters() if p.requires_grad]
    kind, lr, wd = optim["optimizer"], optim["lr"], optim.get("weight_decay", 0.0)
    if kind == "adam":
        optimizer = torch.optim.Adam(params, lr=lr, weight_decay=wd)
    elif kind == "adamw":
        optimizer = torch.optim.AdamW(params, lr=lr, weight_decay=wd)
    else:
        optimizer = torch.optim.SGD(params, lr=lr, weight_decay=wd, momentum=0.9)
    if optim.get("schedule", "constant") == "constant":
        return optimizer
    steps = max(int(module.trainer.estimated_stepping_batches), 1)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=steps)
    return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
