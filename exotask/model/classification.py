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

from ..contracts.task import Task, TaskLabels, mlp_head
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

    def decode_target(self, target: torch.Tensor) -> np.ndarray:
        return np.array(self.options.classes)[target.cpu().numpy()]

    def class_names(self):
        return list(self.options.classes)
