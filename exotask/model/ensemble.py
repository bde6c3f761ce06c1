"""Several trained modules of the same tasks tested as one: the offline twin of an exported ensemble graph
(``exotask evaluate --ckpt A --ckpt B --data PATH``)."""

from __future__ import annotations

from collections.abc import Sequence

import lightning as L
import torch
from torch import nn

from .module import MultiTaskModule


class EnsembleModule(MultiTaskModule):
    """``forward`` gives, per task, the members' raw outputs averaged by the task's own
    :meth:`~exotask.contracts.task.Task.average` (the rule the exported ensemble graph runs); testing, metrics and
    reports are :class:`MultiTaskModule`'s, on those outputs. It is tested, never trained or changed: it has no
    backbone or heads of its own (``attach`` is the first member's, ``window_scale`` every member's, for the
    record; each member reads its own). The members must be checked first
    (:func:`exotask.model.checkpoint.check_ensemble`)."""

    def __init__(self, members: Sequence[MultiTaskModule]):
        L.LightningModule.__init__(self)  # no backbone or heads of its own: the members hold them
        first = members[0]
        self.members = nn.ModuleList([m.eval() for m in members])
        self.weighting = None
        self.tasks = dict(first.tasks)
        self.attach = dict(first.attach)
        self.window_scale = set().union(*(m.window_scale for m in members))
        self.loss_weights = dict(first.loss_weights)
        self.optim = dict(first.optim)
        self.description = dict(first.description)
        self.val_metrics = self._metrics("val")
        self.test_metrics = self._metrics("test")
        self._epoch_values = {}

    def forward(self, x: torch.Tensor, tasks: list[str] | None = None,
                scale: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        names = list(self.tasks) if tasks is None else tasks
        outs = [m(x, names, scale) for m in self.members]
        return {t: self.tasks[t].average(torch.stack([o[t] for o in outs])) for t in names}

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        raise RuntimeError("an ensemble is tested, not trained: train its members")

    def configure_optimizers(self):
        raise RuntimeError("an ensemble is tested, not trained: train its members")

    def add_task(self, *args, **kwargs) -> None:
        raise RuntimeError("an ensemble's tasks are its members': add a head to each member")

    def remove_task(self, name: str) -> None:
        raise RuntimeError("an ensemble's tasks are its members': remove the head from each member")
