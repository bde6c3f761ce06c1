"""``ClassificationTask``: what every per-sample classification task shares (an MLP head with one logit per class,
cross-entropy, accuracy / balanced accuracy / macro-F1 / confusion matrix, class names out, softmax in the
exported graph), so a plugin writes only its ``labels``. Public as ``exotask.api.ClassificationTask``."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import torch
from torch import nn
from torchmetrics.classification import MulticlassAccuracy, MulticlassConfusionMatrix, MulticlassF1Score

from ..contracts.task import Task, TaskLabels, mlp_head, output_layer
from ..errors import DataError
from .metrics import BalancedAccuracy


class ClassificationTask(Task):
    """Base class of a task that gives each sample one of ``options.classes``.

    Its ``Options`` must have ``classes`` (names, in class-index order) and ``hidden`` (the head's hidden widths),
    and may have ``dropout``. A subclass implements :meth:`labels` (usually with :meth:`labels_from_names`) and the
    class attributes of :class:`~exotask.contracts.task.Task`; everything else is here.
    """

    def __init__(self, options=None):
        super().__init__(options)
        for field in ("classes", "hidden"):
            if not hasattr(self.options, field):
                raise TypeError(f"{type(self).__name__}.Options needs a '{field}' field (ClassificationTask)")

    def labels_from_names(self, names: np.ndarray, lookup: Mapping[str, int] | None = None) -> TaskLabels:
        """Targets from per-sample class names (``lookup``: name → class index, default: the position in
        ``classes``); names it does not hold, and ``""``, are masked."""
        lookup = {c: i for i, c in enumerate(self.options.classes)} if lookup is None else lookup
        unique, inverse = np.unique(np.asarray(names), return_inverse=True)
        codes = np.array([lookup.get(str(n), -1) for n in unique], dtype=np.int64)[inverse.reshape(-1)]
        valid = codes >= 0
        return TaskLabels(np.where(valid, codes, 0), valid)

    def build_head(self, in_shape: tuple[int, int]) -> nn.Module:
        return mlp_head(in_shape, self.options.hidden, len(self.options.classes), getattr(self.options, "dropout", 0.0))

    def loss(self, output: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return nn.functional.cross_entropy(output, target, reduction="none")

    def metrics(self):
        k = len(self.options.classes)
        return {
            "accuracy": MulticlassAccuracy(num_classes=k, average="micro"),
            "balanced_accuracy": BalancedAccuracy(num_classes=k),
            "macro_f1": MulticlassF1Score(num_classes=k, average="macro"),
            "confusion": MulticlassConfusionMatrix(num_classes=k),
        }

    def decode(self, output: torch.Tensor) -> np.ndarray:
        return np.array(self.options.classes)[output.detach().argmax(dim=-1).cpu().numpy()]

    def export_decode(self, output: torch.Tensor) -> torch.Tensor:
        """Logits → class probabilities (softmax), in ``class_names()`` order."""
        return torch.softmax(output, dim=-1)

    def average(self, outputs: torch.Tensor) -> torch.Tensor:
        """Members' logits ``(members, batch, classes)`` → the log of their mean class probabilities: logits
        whose softmax is the members' average probability of each class."""
        return torch.logsumexp(torch.log_softmax(outputs, dim=-1), dim=0) - math.log(outputs.shape[0])

    def remove_offset(self, head: nn.Module, output: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
        """Shift each class's logit by a constant, folded into the output layer's bias: the shifts that minimise
        the cross-entropy of the calibration windows (:func:`logit_shifts`). ``C − 1`` numbers: where the
        wearer's windows sit against the decision boundaries, nothing about the boundaries' shape."""
        names = self.class_names()
        absent = [n for i, n in enumerate(names) if not bool((target == i).any())]
        if absent:
            raise DataError(f"no calibration window of {', '.join(absent)}: every class's logit shift needs some")
        shift = logit_shifts(output, target, len(names))
        last = output_layer(head)
        if last.bias is None:
            raise TypeError(f"the output layer of '{self.name}' has no bias to shift")
        with torch.no_grad():
            last.bias.add_(shift.to(last.bias))
        return {f"logit_shift/{n}": float(v) for n, v in zip(names, shift)}

    def decode_target(self, target: torch.Tensor) -> np.ndarray:
        return np.array(self.options.classes)[target.cpu().numpy()]

    def class_names(self):
        return list(self.options.classes)


def logit_shifts(logits: torch.Tensor, target: torch.Tensor, n_classes: int, ridge: float = 1e-4) -> torch.Tensor:
    """The constant per-class shifts ``b`` of ``logits`` ``(n, C)`` that minimise the mean cross-entropy of
    ``softmax(logits + b)`` against ``target``, with a small ridge ``ridge·|b|²`` (a class the windows never
    contradict would otherwise drift), centred to a zero mean (a shift common to every class changes nothing).
    Convex in ``b``: L-BFGS in float64 finds the minimum."""
    z = logits.detach().double()
    y = target.detach().long()
    b = torch.zeros(n_classes, dtype=torch.float64, device=z.device, requires_grad=True)
    opt = torch.optim.LBFGS([b], lr=1.0, max_iter=200, tolerance_grad=1e-10, tolerance_change=1e-12,
                            line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = nn.functional.cross_entropy(z + b, y) + ridge * (b * b).sum()
        loss.backward()
        return loss

    with torch.enable_grad():
        opt.step(closure)
    return (b - b.mean()).detach().float()
