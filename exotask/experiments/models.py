"""The models of the data-efficiency experiment, as registered builders (like the task registry): each builds, for
one run, the module whose head of the experiment's task trains (:class:`exotask.workflows.transfer.HeadModel`);
the experiment trains every one of them through :func:`exotask.workflows.transfer.train_head` on the same
cycles and tests them on the same windows.

A new variant is a function of a :class:`Build` registered with :func:`register`::

    @register("pretrained_half", "Model 1 with blocks 1-4 frozen", short="Model 1 (half)")
    def pretrained_half(b: Build) -> HeadModel:
        return on_backbone(b, frozen=["block1", "block2", "block3", "block4"])
"""

from __future__ import annotations

import copy
import difflib
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from ..config import ExotaskConfig
from ..errors import ConfigError
from ..model.backbone import TABLE1
from ..model.checkpoint import load_model
from ..model.module import MultiTaskModule
from ..model.specs import BackboneSpec
from ..workflows.tasks import ResolvedTask
from ..workflows.transfer import HeadModel


@dataclass(frozen=True)
class Build:
    """What a builder gets: the run's ``config``, the ``head`` to train (the experiment's task, its attach block,
    its window scale; loss weight 1), the ``backbone`` checkpoint of the run (pretrained without the person, for
    per-user calibration) and its block ``spec``, and ``head_state``: the weights of the head trained on the other
    people, for the variants that start from it."""

    config: ExotaskConfig
    head: ResolvedTask
    backbone: Path | None
    spec: BackboneSpec
    head_state: dict | None = None


@dataclass(frozen=True)
class ModelVariant:
    """A registered model: its ``name`` (``experiment.models``), its ``title`` in tables and figures, a ``short``
    name for paired differences, its builder, and what it needs: ``trains`` (False: the head is scored as built,
    trained on other people only), ``backbone`` (a pretrained checkpoint), ``per_subject`` (per-user calibration
    only), ``population_head`` (starts from the head trained on the other people), ``joint`` (the backbone's own
    head of the task: experiment.pretrain_task must include the task)."""

    name: str
    title: str
    short: str
    build: Callable[[Build], HeadModel]
    trains: bool = True
    backbone: bool = True
    per_subject: bool = False
    population_head: bool = False
    joint: bool = False


#: every registered model, by name, in registration order (the order tables list them)
MODELS: dict[str, ModelVariant] = {}


def register(name: str, title: str, *, short: str | None = None, **needs: bool) -> Callable:
    """Register the decorated builder as model ``name`` (``needs``: the :class:`ModelVariant` flags); a name
    registered twice is an error naming both builders."""

    def add(build: Callable[[Build], HeadModel]) -> Callable[[Build], HeadModel]:
        if name in MODELS:
            first = MODELS[name].build
            raise ValueError(f"model '{name}' is registered twice: {first.__module__}.{first.__qualname__} and"
                             f" {build.__module__}.{build.__qualname__}")
        MODELS[name] = ModelVariant(name, title, short or title, build, **needs)
        return build

    return add


def known_model(name: str) -> ModelVariant:
    """The registered model ``name``; an unknown one is a one-line error with the close matches."""
    if name in MODELS:
        return MODELS[name]
    close = difflib.get_close_matches(name, list(MODELS), n=2)
    hint = f"; did you mean {' or '.join(close)}?" if close else ""
    raise ConfigError(f"unknown model '{name}' of the data-efficiency experiment; known: {', '.join(MODELS)}{hint}")


def on_backbone(b: Build, frozen: list[str] | None = None, bn_fixed: bool | None = None) -> HeadModel:
    """A new head of the task on the run's pretrained backbone (a pretrained head of the task itself is replaced),
    the blocks ``frozen`` (default: all) and every other head frozen, from random weights or ``b.head_state``;
    BatchNorm statistics of frozen blocks fixed unless ``bn_fixed`` is False (default: transfer.head.bn_fixed)."""
    module = load_model(b.backbone).module.train()  # Lightning keeps module modes; frozen parts go back to eval per batch
    if b.head.name in module.tasks:  # pretrained jointly with the task: a new head of it
        module.remove_task(b.head.name)
    blocks = list(module.backbone.names) if frozen is None else frozen
    fixed = b.config.transfer.head.bn_fixed if bn_fixed is None else bn_fixed
    return HeadModel.new(module, b.head, blocks, fixed, b.head_state)


def own_head(b: Build) -> HeadModel:
    """The backbone's own head of the task, pretrained jointly with it: every block and the other heads frozen."""
    module = load_model(b.backbone).module.train()
    if b.head.name not in module.tasks or module.attach[b.head.name] != b.head.attach:
        raise ConfigError(f"{b.config.source}: the joint-head models need the backbone {b.backbone} pretrained with a"
                          f" head of '{b.head.name}' at {b.head.attach}; it has {dict(module.attach)}")
    return HeadModel.own(module, b.head.name, list(module.backbone.names), b.config.transfer.head.bn_fixed)


def fresh(b: Build, blocks: int) -> HeadModel:
    """The head on the first ``blocks`` blocks of the backbone's structure (0: on the raw input), every weight
    from random values and trainable."""
    attach = b.head.attach if blocks else "input"
    spec = BackboneSpec(blocks=list(b.spec.blocks[:blocks]) if blocks else [TABLE1[0]])  # unused by an input head
    module = MultiTaskModule(spec, {b.head.name: b.head.task}, {b.head.name: attach},
                             window_scale={b.head.name} if b.head.window_scale else set())
    return HeadModel(module, b.head.name)


@register("pretrained", "Model 1: frozen pretrained blocks + head at the attach block", short="Model 1")
def pretrained(b: Build) -> HeadModel:
    return on_backbone(b)


@register("pretrained_bn", "Model 1, BatchNorm statistics adapting to the new task's data")
def pretrained_bn(b: Build) -> HeadModel:
    return on_backbone(b, bn_fixed=False)


@register("finetuned", "pretrained blocks fine-tuned with the head")
def finetuned(b: Build) -> HeadModel:
    return on_backbone(b, frozen=[], bn_fixed=False)


@register("scratch", "Model 2: the same blocks + head from scratch", short="Model 2", backbone=False)
def scratch(b: Build) -> HeadModel:
    return fresh(b, int(b.head.attach.removeprefix("block")))  # Model 1's structure up to the attach block


@register("mlp", "Model 3: MLP on the raw input", short="Model 3", backbone=False)
def mlp(b: Build) -> HeadModel:
    return fresh(b, 0)


@register("population", "Model 1's structure, head trained on the other people only (no calibration)",
          short="population head", trains=False, per_subject=True, population_head=True)
def population(b: Build) -> HeadModel:
    return on_backbone(b)


@register("population_calibrated", "Model 1's structure, head trained on the other people, then on the person's"
          " cycles", short="population head calibrated", per_subject=True, population_head=True)
def population_calibrated(b: Build) -> HeadModel:
    return on_backbone(b)


@register("joint_head", "the backbone's own head of the task, pretrained jointly with it on the other people (no"
          " calibration)", short="joint head", trains=False, joint=True)
def joint_head(b: Build) -> HeadModel:
    return own_head(b)


@register("joint_head_calibrated", "the backbone's own head of the task, pretrained jointly with it, then on the"
          " person's cycles", short="joint head calibrated", joint=True)
def joint_head_calibrated(b: Build) -> HeadModel:
    return own_head(b)


def build(name: str, b: Build) -> HeadModel:
    """Model ``name`` for one run (``b.head`` trained with loss weight 1, as a head trained alone)."""
    head = replace(b.head, task=copy.deepcopy(b.head.task), loss_weight=1.0)  # every model gets its own instance
    return known_model(name).build(replace(b, head=head))
