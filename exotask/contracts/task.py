"""The task plugin contract: everything a task declares so that exotask can train, evaluate and serve it.

A task plugin is a subclass of :class:`Task`, published under the entry-point group ``exotask.tasks``
(name = :attr:`Task.name`). The core never imports a plugin; it finds them through package metadata
(:mod:`exotask.contracts.registry`). See ``docs/how-to/write-a-task-plugin.md`` for a complete, runnable example.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np
import torch
from pydantic import BaseModel
from torch import nn
from torchmetrics import Metric

from ..recordings.recording import Recording
from .checks import class_violations
from .options import NoOptions


class TaskLabels(NamedTuple):
    """Per-sample targets of one recording for one task.

    ``target[i]`` is what a window *ending* at sample ``i`` should predict: shape ``(n, ...)``, float32 for
    regression or int64 class indices. ``valid[i]`` is False where the sample has no label (it is masked out
    of loss and metrics, never guessed).
    """

    target: np.ndarray
    valid: np.ndarray


class Task(ABC):
    """Base class of every task plugin.

    Class attributes (read without instantiating, e.g. by ``exotask tasks``):

    - ``name``: unique, CLI-facing name (``--tasks NAME``); must equal the entry-point name.
    - ``description``: one line.
    - ``requires``: capabilities a recording must provide for this task to label it, from
      :meth:`Recording.provides` (``"contact"``, ``"label:terrain"``, …). Recordings lacking one are reported
      and contribute no labels for this task.
    - ``requires_hint``: one line telling users how to provide what is required.
    - ``attach``: default backbone block the head reads (``"block2"``, ``"block9"``; overridable in config).
    - ``outputs``: one line describing what :meth:`decode` returns.
    - ``Options``: a pydantic model of the task's settings (config key ``tasks.<name>.options``).

    Instances are built with validated options: ``Task(options)`` → ``self.options``.
    """

    name: ClassVar[str]
    description: ClassVar[str]
    requires: ClassVar[frozenset[str]] = frozenset()
    requires_hint: ClassVar[str] = ""
    attach: ClassVar[str]
    outputs: ClassVar[str]
    Options: ClassVar[type[BaseModel]] = NoOptions

    def __init__(self, options: BaseModel | Mapping[str, Any] | None = None):
        if isinstance(options, BaseModel):
            options = options.model_dump()
        self.options = self.Options.model_validate(dict(options or {}))

    @abstractmethod
    def labels(self, recording: Recording) -> TaskLabels:
        """Per-sample targets and validity mask for one recording (which provides everything in ``requires``)."""

    @abstractmethod
    def build_head(self, in_shape: tuple[int, int]) -> nn.Module:
        """The head module; its input is the attached block's output ``(batch, channels, length)``."""

    @abstractmethod
    def loss(self, output: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Per-sample loss, shape ``(batch,)`` (the core masks, averages and weights it)."""

    @abstractmethod
    def metrics(self) -> Mapping[str, Metric]:
        """Fresh torchmetrics metrics by name, updated with ``(output, target)`` of valid samples only.

        They are logged as ``<task>/<name>``.
        """

    def decode(self, output: torch.Tensor) -> np.ndarray:
        """Turn raw head outputs ``(batch, ...)`` into what a user wants (default: the raw values)."""
        return output.detach().cpu().numpy()

    def export_decode(self, output: torch.Tensor) -> torch.Tensor:
        """Raw head outputs ``(batch, ...)`` → the decoded value a robot uses, **in torch operations** (they
        become part of the exported ONNX graph, and ``exotask predict`` decodes with this same function).

        Classification tasks return class probabilities ``(batch, n_classes)``; regression tasks a number per
        window ``(batch,)`` or a few ``(batch, k)``. Default: the raw output (the output ``<task>`` of the graph
        then equals ``<task>_raw``). Use only operations ONNX has (arithmetic, ``softmax``, ``atan2``, ...).
        """
        return output

    def average(self, outputs: torch.Tensor) -> torch.Tensor:
        """Raw head outputs of several models of this task, stacked ``(members, batch, ...)`` → one raw output
        ``(batch, ...)`` whose :meth:`export_decode` is the ensemble's value (``exotask export --ckpt A --ckpt B``),
        **in torch operations** (they become part of the exported graph).

        Default: the mean over members, right when the raw output is the value itself (a regression of a
        number). Override it when averaging raw outputs is not averaging what they stand for (class logits: the
        class probabilities are averaged; an angle as (cos, sin): unit vectors), or raise
        ``NotImplementedError`` when the task's outputs cannot be combined: exporting an ensemble then refuses
        with your message.
        """
        return outputs.mean(dim=0)

    def remove_offset(self, head: nn.Module, output: torch.Tensor, target: torch.Tensor) -> Mapping[str, float]:
        """Offset calibration (``exotask calibrate --method offset``; a head recipe's ``method: offset``): change
        ``head``'s parameters in place so that its constant error on a new wearer's or lab's calibration windows is
        gone, and nothing else; nothing trains.

        ``output`` is the head's raw output on the calibration windows' labelled samples ``(n, ...)`` (computed in
        eval mode, without gradients, on the head's device), ``target`` their targets as :meth:`labels` made them
        (float32, or int64 class indices). Estimate the one constant your outputs are off by (a phase's lead, a
        regression's bias, ...) and fold it into the head's parameters, e.g. its output layer: ``head`` is the
        module the model runs, possibly wrapped by the core (``window_scale``), so reach that layer through
        :func:`output_layer`, not by position. The checkpoint, its export and the streaming predictor then carry
        it with no code of yours. Return what was removed, by name (logged, stored beside the head and in the
        run's metrics).

        Default: ``NotImplementedError``, the task offers no offset calibration (``exotask calibrate`` then says so
        in one line). Calibration hands this method the training windows only, never the test windows.
        """
        raise NotImplementedError(f"task '{self.name}' offers no offset calibration")

    def decode_target(self, target: torch.Tensor) -> np.ndarray:
        """Turn targets (as made by :meth:`labels`) into the same form as :meth:`decode` (default: decode them)."""
        return self.decode(target)

    def class_names(self) -> Sequence[str] | None:
        """For classification tasks: the name of each class index (None for regression)."""
        return None


def mlp_head(in_shape: tuple[int, int], hidden: Sequence[int], out_features: int, dropout: float = 0.0) -> nn.Module:
    """Flatten → (Linear → ReLU [→ Dropout])* → Linear: the paper's head, with a linear output layer."""
    layers: list[nn.Module] = [nn.Flatten()]
    width = in_shape[0] * in_shape[1]
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        if dropout > 0:
            layers.append(nn.Dropout(dropout))
        width = h
    layers.append(nn.Linear(width, out_features))
    return nn.Sequential(*layers)


def output_layer(head: nn.Module) -> nn.Linear:
    """The output layer of a head: its last :class:`torch.nn.Linear` in registration order (the last one
    :func:`mlp_head` builds; a head whose output layer is not its last registered Linear finds its own), where
    :meth:`Task.remove_offset` folds a constant into the outputs (``W x + b`` → ``R W x + R b + c``)."""
    linear = [m for m in head.modules() if isinstance(m, nn.Linear)]
    if not linear:
        raise TypeError(f"the head {type(head).__name__} has no nn.Linear layer to fold an offset into")
    return linear[-1]


def contract_violations(obj: object, entry_name: str) -> list[str]:
    """What is wrong with an object published as task ``entry_name`` (empty list: it honours the contract)."""
    problems = class_violations(obj, Task, "exotask.api.Task", entry_name, ("name", "description", "attach", "outputs"))
    if inspect.isclass(obj) and issubclass(obj, Task) and not isinstance(obj.requires, (set, frozenset, tuple, list)):
        problems.append("requires must be a set of capability strings")
    return problems
