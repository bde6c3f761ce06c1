"""exotask's built-in loss-weighting strategies, registered under the entry-point group ``exotask.weightings``
exactly as a third party registers its own (docs/how-to/write-a-loss-weighting.md).

Every strategy receives, per training batch, the masked mean loss of each task that has labelled samples in the
batch, already multiplied by that task's ``tasks.<name>.loss_weight``:

- ``sum``: their sum (what exotask does when no strategy is named; with ``loss_weight`` set per task, fixed weights).
- ``fixed``: their sum with weights given in one place, ``train.weighting.options.weights`` (a sweep over weights
  edits one mapping); unnamed tasks weigh 1.
- ``uncertainty``: homoscedastic uncertainty weighting (Kendall, Gal & Cipolla, CVPR 2018), one learnable
  ``s_k = log σ_k²`` per task: ``Σ_k ½·exp(−s_k)·L_k + ½·s_k``.
- ``dwa``: dynamic weight average (Liu, Johns & Davison, CVPR 2019): ``λ_k = K·softmax_k(r_k / T)`` with
  ``r_k = L_k(t−1) / L_k(t−2)``, the ratio of task ``k``'s mean training loss over the last two epochs
  (``λ_k = 1`` in the first two epochs), so a task whose loss stopped falling gains weight.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from pydantic import BaseModel, ConfigDict, Field
from torch import nn
from torchmetrics import MeanMetric

from exotask.api import ConfigError, LossWeighting


class SumWeighting(LossWeighting):
    name = "sum"
    description = "sum of the task losses (each times its tasks.<name>.loss_weight)"

    def forward(self, losses: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return torch.stack(list(losses.values())).sum()


class FixedOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")
    weights: dict[str, float] = Field(default_factory=dict, description="weight per task name; unnamed tasks: 1")


class FixedWeighting(LossWeighting):
    name = "fixed"
    description = "weighted sum with the weights given in train.weighting.options.weights"
    Options = FixedOptions

    def __init__(self, tasks=(), options=None):
        super().__init__(tasks, options)
        unknown = sorted(set(self.options.weights) - set(self.task_names)) if self.task_names else []
        if unknown:
            raise ConfigError(f"train.weighting.options.weights names {', '.join(unknown)}, which this fit does not"
                              f" train (tasks: {', '.join(self.task_names)})")
        negative = sorted(n for n, w in self.options.weights.items() if w < 0)
        if negative:
            raise ConfigError(f"train.weighting.options.weights: weight of {negative[0]} must be >= 0")

    def forward(self, losses: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return torch.stack([self.options.weights.get(n, 1.0) * l for n, l in losses.items()]).sum()

    def weights(self) -> dict[str, float]:
        return {n: float(self.options.weights.get(n, 1.0)) for n in self.task_names}


class UncertaintyOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")
    init_log_variance: float = Field(default=0.0, description="initial s_k = log σ_k² of every task")


class UncertaintyWeighting(LossWeighting):
    name = "uncertainty"
    description = "learned homoscedastic uncertainty weights (Kendall et al. 2018): Σ ½exp(−s)L + ½s"
    Options = UncertaintyOptions

    def __init__(self, tasks=(), options=None):
        super().__init__(tasks, options)
        self.log_variance = nn.Parameter(torch.full((len(self.task_names),), float(self.options.init_log_variance)))

    def forward(self, losses: Mapping[str, torch.Tensor]) -> torch.Tensor:
        s = {n: self.log_variance[self.task_index[n]] for n in losses}
        terms = [0.5 * torch.exp(-s[n]) * l + 0.5 * s[n] for n, l in losses.items()]
        return torch.stack(terms).sum()

    def weights(self) -> dict[str, float]:
        w = (0.5 * torch.exp(-self.log_variance.detach())).tolist()
        return dict(zip(self.task_names, w))


class DwaOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")
    temperature: float = Field(default=2.0, gt=0, description="T: higher = weights closer to equal (paper: 2)")


class DynamicWeightAverage(LossWeighting):
    name = "dwa"
    description = "dynamic weight average (Liu et al. 2019): weights from each task's loss ratio over the last epochs"
    Options = DwaOptions

    def __init__(self, tasks=(), options=None):
        super().__init__(tasks, options)
        k = len(self.task_names)
        # the mean training loss of each task in the last two epochs (row 0: t-2, row 1: t-1), and how many epochs
        # have ended: buffers, so they are in every checkpoint and a resumed fit continues with the same weights
        self.register_buffer("history", torch.ones(2, k))
        self.register_buffer("epochs", torch.zeros((), dtype=torch.long))
        self.register_buffer("lam", torch.ones(k))
        # epoch means through torchmetrics, so they are reduced across processes under DDP
        self.epoch_loss = nn.ModuleList(MeanMetric() for _ in range(k))

    def forward(self, losses: Mapping[str, torch.Tensor]) -> torch.Tensor:
        if self.training:
            for n, l in losses.items():
                self.epoch_loss[self.task_index[n]].update(l.detach())
        return torch.stack([self.lam[self.task_index[n]] * l for n, l in losses.items()]).sum()

    def on_train_epoch_end(self) -> None:
        latest = self.history[1].clone()
        for i, m in enumerate(self.epoch_loss):
            if m.update_called:  # a task without labels this epoch keeps its last value
                latest[i] = m.compute().to(latest)
            m.reset()
        self.history.copy_(torch.stack([self.history[1], latest]))
        self.epochs += 1
        if int(self.epochs) >= 2:
            ratio = self.history[1] / self.history[0].clamp_min(1e-12)
            self.lam.copy_(len(self.task_names) * torch.softmax(ratio / self.options.temperature, dim=0))

    def weights(self) -> dict[str, float]:
        return dict(zip(self.task_names, self.lam.tolist()))
