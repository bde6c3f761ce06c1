"""The loss-weighting contract: how the per-task losses of a joint fit become the one loss that is minimised.

A strategy is a subclass of :class:`LossWeighting` (a ``torch.nn.Module``), published under the entry-point
group ``exotask.weightings`` (name = :attr:`LossWeighting.name`), chosen with ``train.weighting`` in a config.
Its learnable parameters are module parameters (the optimiser trains them with the model's), and its state
(parameters and buffers) is in the model's ``state_dict``, hence in every checkpoint. exotask's own
strategies (``sum``, ``fixed``, ``uncertainty``, ``dwa``) are registered exactly like a third party's.
See ``docs/how-to/write-a-loss-weighting.md``.
"""

from __future__ import annotations

from abc import ABCMeta, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import torch
from pydantic import BaseModel
from torch import nn

from .checks import class_violations
from .options import NoOptions


class LossWeighting(nn.Module, metaclass=ABCMeta):
    """Base class of every loss-weighting strategy.

    Class attributes: ``name`` (config name, equal to the entry-point name), ``description`` (one line) and
    ``Options`` (a pydantic model: ``train.weighting.options``). Built as ``Strategy(tasks, options)`` with the
    names of the tasks trained jointly, in a fixed order; ``self.task_names`` and ``self.options`` hold them, and
    ``self.task_index`` maps each name to its position (the index of its per-task parameters).
    """

    name: ClassVar[str]
    description: ClassVar[str]
    Options: ClassVar[type[BaseModel]] = NoOptions

    def __init__(self, tasks: Sequence[str] = (), options: BaseModel | Mapping[str, Any] | None = None):
        super().__init__()
        if isinstance(options, BaseModel):
            options = options.model_dump()
        self.task_names = list(tasks)
        self.task_index = {n: i for i, n in enumerate(self.task_names)}
        self.options = self.Options.model_validate(dict(options or {}))

    @abstractmethod
    def forward(self, losses: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The training loss of one batch, a scalar, from ``losses``: the masked mean loss of each task that has
        labelled samples in the batch (already multiplied by that task's ``loss_weight``), by task name, a
        subset of ``task_names``. ``self.training`` is True in training steps (accumulate epoch statistics
        only then)."""

    def weights(self) -> dict[str, float]:
        """The current weight of each task, for the logs (``train/<task>/weight``); default: none logged."""
        return {}

    def on_train_epoch_end(self) -> None:
        """Called once at the end of every training epoch (after its validation), e.g. to update weights from the
        epoch's losses. Default: nothing."""


def weighting_violations(obj: object, entry_name: str) -> list[str]:
    """What is wrong with an object published as weighting ``entry_name`` (empty: it honours the contract)."""
    return class_violations(obj, LossWeighting, "exotask.api.LossWeighting", entry_name, ("name", "description"))
