"""Metrics shared by tasks: circular errors for periodic targets such as gait phase, and balanced accuracy over
the classes present for classification tasks."""

from __future__ import annotations

import torch
from torchmetrics import Metric
from torchmetrics.classification import MulticlassConfusionMatrix


def circular_difference(pred: torch.Tensor, target: torch.Tensor, period: float = 100.0) -> torch.Tensor:
    """Signed shortest difference ``pred - target`` on a circle of ``period`` (in [-period/2, period/2))."""
    half = period / 2.0
    return torch.remainder(pred - target + half, period) - half


def _circular_rmse_update(pred: torch.Tensor, target: torch.Tensor, period: float) -> tuple[torch.Tensor, int]:
    if pred.shape != target.shape:
        raise ValueError(f"pred and target must have the same shape, got {tuple(pred.shape)} and {tuple(target.shape)}")
    d = circular_difference(pred.double(), target.double(), period)
    return (d * d).sum(), d.numel()


def _circular_rmse_compute(sum_sq: torch.Tensor, n: torch.Tensor | int) -> torch.Tensor:
    return torch.sqrt(sum_sq / n)


def circular_rmse(pred: torch.Tensor, target: torch.Tensor, period: float = 100.0) -> torch.Tensor:
    """RMSE with circular differences: on a 0–100 % cycle, 99 % vs 1 % is an error of 2 %."""
    s, n = _circular_rmse_update(pred, target, period)
    return _circular_rmse_compute(s, n)


class CircularRMSE(Metric):
    """Accumulating :func:`circular_rmse` (``period`` = 100 for gait phase in %)."""

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(self, period: float = 100.0, **kwargs):
        super().__init__(**kwargs)
        if not period > 0:
            raise ValueError(f"expected `period` > 0, got {period}")
        self.period = float(period)
        self.add_state("sum_sq", default=torch.tensor(0.0, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("total", default=torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:
        s, n = _circular_rmse_update(pred, target, self.period)
        self.sum_sq += s
        self.total += n

    def compute(self) -> torch.Tensor:
        return _circular_rmse_compute(self.sum_sq, self.total)


class BalancedAccuracy(MulticlassConfusionMatrix):
    """Mean recall over the classes **present** in the targets, for class scores ``(B, n_classes)`` (or class
    indices) against class indices. torchmetrics' class-averaged accuracy counts a class absent from the data as
    recall 0: on a test set without one of three classes it reports 2/3 of the truth; this one does not."""

    def compute(self) -> torch.Tensor:
        cm = super().compute().double()
        support = cm.sum(dim=1)
        present = support > 0
        return (cm.diagonal()[present] / support[present]).mean().float()
