"""Validated run configuration (pydantic); YAML files in ``configs/``.

Unknown or invalid fields are errors that name the field and what is allowed (:func:`format_validation_error`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .backbone import BackboneSpec
from .errors import ConfigError
from .synth import SynthSettings
from .windows import PipelineSettings


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class DataSettings(_Strict):
    path: str | None = Field(default=None, description="folder or file of recordings; null = built-in synthetic set")
    format: str | None = Field(default=None, description="dataset reader (csv, hugadb, ...); null = chosen from the files")
    options: dict[str, Any] = Field(default_factory=dict, description="the reader's options (e.g. hugadb: side, rate_hz)")
    synth: SynthSettings = Field(default_factory=SynthSettings, description="the synthetic set used when path is null")
    subjects: list[str] | None = Field(default=None, description="use only these subjects' recordings")
    exclude_subjects: list[str] = Field(default_factory=list, description="leave these subjects' recordings out")


class TaskSettings(_Strict):
    attach: str | None = Field(default=None, description="backbone block the head reads; null = the plugin's default")
    loss_weight: float = Field(default=1.0, ge=0, description="weight of this task's loss in the sum")
    options: dict[str, Any] = Field(default_factory=dict, description="the plugin's own options (its Options model)")


class SplitSettings(_Strict):
    kind: Literal["random", "recording", "subject"] = Field(
        default="random", description="random: over window ends (the paper's 9:1); recording/subject: by group"
    )
    test_fraction: float = Field(default=0.1, gt=0, lt=1)
    val_fraction: float = Field(default=0.1, ge=0, lt=1, description="of what remains after the test part")
    folds: int | None = Field(default=None, ge=2, description="recording/subject splits: partition the groups into"
                              " this many folds and test on fold `fold` (leave-groups-out cross-validation)")
    fold: int = Field(default=0, ge=0)


class TrainSettings(_Strict):
    optimizer: Literal["adam", "adamw", "sgd"] = "adam"
    lr: float = Field(default=1e-4, gt=0)
    weight_decay: float = Field(default=0.0, ge=0)
    batch_size: int = Field(default=128, ge=1)
    epochs: int = Field(default=20, ge=1)
    schedule: Literal["constant", "cosine"] = Field(
        default="constant", description="learning rate: constant (the paper), or cosine decay to 0 over the run")
    checkpoint: Literal["best", "last"] = Field(default="best", description="keep the best-val-loss or the last epoch")
    accelerator: str = Field(default="cpu", description="Lightning accelerator: cpu, gpu, auto")
    num_workers: int = Field(default=0, ge=0, description="DataLoader workers (windows are built per batch)")

    def optim(self) -> dict:
        """What the module's ``configure_optimizers`` needs."""
        return self.model_dump(include={"optimizer", "lr", "weight_decay", "schedule"})


class TransferSettings(_Strict):
    """Frozen-backbone transfer of a new task onto a trained model (``exotask transfer``)."""

    epochs: int = Field(default=10, ge=1, description="training epochs of the new head (the paper's TC: 10)")
    freeze: str = Field(default="all", description="blocks kept fixed: all, none, N (blocks 1..N) or block1,block2,...")
    bn_fixed: bool = Field(default=True, description="keep BatchNorm statistics of frozen blocks fixed")
    train_cycles: int | None = Field(default=5, ge=1, description="gait cycles per class that train (needs contact)")
    train_seconds: float | None = Field(default=None, gt=0, description="seconds per class that train, instead of cycles")
    piece_seconds: float = Field(default=1.0, gt=0, description="length of each contiguous stretch with train_seconds")
    keep_overlap: bool = Field(default=False, description="keep test windows overlapping a training interval (paper)")


class ExperimentSettings(_Strict):
    """The data-efficiency experiment (``exotask experiment data-efficiency``)."""

    seeds: list[int] = Field(default=[0, 1, 2, 3, 4], min_length=1)
    cycles: list[int] = Field(default=[5], min_length=1, description="training cycles per class to sweep")
    pretrain_epochs: int = Field(default=20, ge=1, description="GPR pretraining epochs (one model per seed)")
    pretrain_stride: int = Field(default=3, ge=1, description="window-end stride of GPR pretraining")
    curve_windows: int = Field(default=3000, ge=100, description="test windows scored after each epoch for the curves")
    pretrain_exclude_subjects: list[str] = Field(default_factory=list, description="subjects kept out of GPR"
                                                 " pretraining (so Model 1's backbone never saw them)")
    models: list[Literal["pretrained", "pretrained_bn", "finetuned", "scratch", "mlp"]] = Field(
        default=["pretrained", "scratch", "mlp"], min_length=1,
        description="pretrained = Model 1, scratch = Model 2, mlp = Model 3; pretrained_bn and finetuned are diagnostics")


class ExotaskConfig(_Strict):
    seed: int = 0
    tasks: dict[str, TaskSettings] = Field(default_factory=lambda: {"gait_phase": TaskSettings()})
    data: DataSettings = Field(default_factory=DataSettings)
    pipeline: PipelineSettings = Field(default_factory=PipelineSettings)
    backbone: BackboneSpec = Field(default_factory=BackboneSpec)
    split: SplitSettings = Field(default_factory=SplitSettings)
    train: TrainSettings = Field(default_factory=TrainSettings)
    transfer: TransferSettings = Field(default_factory=TransferSettings)
    experiment: ExperimentSettings = Field(default_factory=ExperimentSettings)


def _allowed(model: type[BaseModel] | None, loc: tuple) -> list[str]:
    """Field names allowed at the parent of ``loc`` (walking nested models), for 'unknown field' errors."""
    parts = list(loc[:-1])
    while parts and model is not None:
        field = model.model_fields.get(str(parts.pop(0)))
        if field is None:
            return []
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            model = ann
            continue
        inner = [a for a in getattr(ann, "__args__", ()) if isinstance(a, type) and issubclass(a, BaseModel)]
        model = inner[0] if inner else None
        if parts:  # dict[str, Model] / list[Model]: the next part is a key or an index
            parts.pop(0)
    return sorted(model.model_fields) if model is not None else []


def format_validation_error(exc: ValidationError, source: str, model: type[BaseModel], prefix: str = "") -> str:
    """One line naming the (first) offending field, what was given and what is allowed."""
    err = exc.errors()[0]
    loc = tuple(err["loc"])
    where = prefix + ".".join(str(p) for p in loc)
    more = f" (and {len(exc.errors()) - 1} more problem(s))" if len(exc.errors()) > 1 else ""
    if err["type"] == "extra_forbidden":
        allowed = _allowed(model, loc)
        hint = f"; allowed: {', '.join(allowed)}" if allowed else ""
        return f"{source}: unknown field '{where}'{hint}{more}"
    given = err.get("input")
    given_s = f" (got {given!r})" if not isinstance(given, (dict, list)) else ""
    return f"{source}: {where}: {err['msg']}{given_s}{more}"


def parse_config(data: dict[str, Any] | None, source: str = "config") -> ExotaskConfig:
    try:
        return ExotaskConfig.model_validate(data or {})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, ExotaskConfig)) from None


def load_config(path: str | os.PathLike | None) -> ExotaskConfig:
    """Read a YAML config (None = all defaults)."""
    if path is None:
        return ExotaskConfig()
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {p} does not exist")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{p}{line}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of settings at the top level, got {type(data).__name__}")
    return parse_config(data, str(p))


def dump_config(config: ExotaskConfig) -> str:
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
