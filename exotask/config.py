"""Validated run configuration (pydantic); YAML files in ``configs/``.

The settings layer: it gathers the settings models of every layer (recordings, data, model) into one
:class:`ExotaskConfig`. Unknown or invalid fields are errors that name the file, every offending field and what
is allowed (:func:`exotask.errors.format_validation_error`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from .data.augment import AugmentSettings
from .data.pipeline import PipelineSettings
from .data.specs import GroupSplit, RandomSplit, pieces_per_class
from .errors import ConfigError, format_validation_error
from .gait.contact import ContactSettings
from .model.specs import BackboneSpec, OptimSettings, WeightingSettings
from .recordings.synth import SynthSettings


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
    window_scale: bool = Field(default=False, description="also hand the head each window's per-channel minimum and"
                               " maximum before min–max scaling (the offset and range the scaling removes)")

    @classmethod
    def of_record(cls, record: dict[str, Any]) -> "TaskSettings":
        """The settings a checkpoint's task record (``exotask.tasks.<name>``) was trained with."""
        return cls(attach=record["attach"], loss_weight=record["loss_weight"], options=record["options"],
                   window_scale=record.get("window_scale", False))


class SplitSettings(_Strict):
    kind: Literal["random", "recording", "subject"] = Field(
        default="random", description="random: over window ends (the paper's 9:1); recording/subject: by group"
    )
    test_fraction: float = Field(default=0.1, gt=0, lt=1)
    val_fraction: float = Field(default=0.1, ge=0, lt=1, description="of what remains after the test part")
    folds: int | None = Field(default=None, ge=2, description="recording/subject splits: partition the groups into"
                              " this many folds and test on fold `fold` (leave-groups-out cross-validation)")
    fold: int = Field(default=0, ge=0)
    test_subjects: list[str] | None = Field(default=None, description="subject split: exactly these people test"
                                            " (instead of test_fraction), so fits of different tasks share them")
    val_subjects: list[str] | None = Field(default=None, description="with test_subjects: these people validate")

    @model_validator(mode="after")
    def _named_subjects(self):
        if (self.test_subjects is not None or self.val_subjects is not None) and self.kind != "subject":
            raise ValueError(f"test_subjects/val_subjects need kind: subject (got kind: {self.kind})")
        if self.val_subjects is not None and self.test_subjects is None:
            raise ValueError("val_subjects needs test_subjects")
        if self.test_subjects is not None and self.folds is not None:
            raise ValueError("give either folds or test_subjects, not both")
        return self

    def spec(self, seed: int) -> RandomSplit | GroupSplit:
        """The typed split this setting asks for (what checkpoints and metrics record)."""
        common = dict(seed=seed, test_fraction=self.test_fraction, val_fraction=self.val_fraction)
        if self.kind == "random":
            return RandomSplit(**common)
        if self.test_subjects is not None:
            return GroupSplit(kind=self.kind, test_subjects=self.test_subjects, val_subjects=self.val_subjects, **common)
        if self.folds is None:
            return GroupSplit(kind=self.kind, **common)
        return GroupSplit(kind=self.kind, folds=self.folds, fold=self.fold, **common)


class TrainSettings(OptimSettings):
    """How a fit trains (the optimiser's settings, :class:`~exotask.model.specs.OptimSettings`, first)."""

    batch_size: int = Field(default=128, ge=1)
    epochs: int = Field(default=20, ge=1)
    checkpoint: Literal["best", "last"] = Field(default="best", description="keep the best-val-loss or the last epoch")
    accelerator: Literal["cpu", "gpu", "cuda", "mps", "auto"] = Field(
        default="cpu", description="Lightning accelerator: cpu, gpu (cuda), mps, auto")
    devices: int | Literal["auto"] = Field(
        default=1, description="devices (GPUs, or CPU processes with a ddp strategy) of this machine to train on;"
        " the batch size is per device, so the global batch is devices × batch_size")
    strategy: Literal["auto", "ddp", "ddp_spawn"] = Field(
        default="auto", description="Lightning strategy: auto (one device), ddp (one process per device, launched"
        " by Lightning or by torchrun/SLURM), ddp_spawn (processes spawned from this one)")
    precision: Literal["32-true", "16-mixed", "bf16-mixed", "64-true"] = Field(
        default="32-true", description="Lightning precision (16-mixed needs a GPU; bf16-mixed runs on CPUs too)")
    num_nodes: int = Field(default=1, ge=1, description="machines to train on (a cluster launcher starts each)")
    loggers: list[Literal["tensorboard", "mlflow", "wandb"]] = Field(
        default_factory=list, description="experiment trackers beside the CSV log (which every run folder keeps):"
        " tensorboard (into <run>/logs/tensorboard), mlflow (MLFLOW_TRACKING_URI, else ./mlruns), wandb"
        " (WANDB_PROJECT, else 'exotask'); each needs its own package installed")
    num_workers: int = Field(default=0, ge=0, description="DataLoader workers (windows are built per batch)")
    weighting: WeightingSettings | None = Field(
        default=None, description="how the tasks' losses are combined in joint training: a strategy of"
        " exotask.weightings (sum, fixed, uncertainty, dwa or a third party's) and its options; null: their sum")
    balance: str | None = Field(default=None, description="a classification task of the fit, or a label column of"
                                " the data (e.g. terrain), whose classes training windows are drawn balanced over"
                                " (each class as often, with replacement; windows without one count as one more"
                                " class); null = uniform")
    augment: AugmentSettings = Field(default_factory=AugmentSettings, description="training windows seen through a"
                                     " randomly turned, re-gained sensor (rotate_deg, gain; default off)")

    @field_validator("devices")
    @classmethod
    def _devices_positive(cls, v):
        if isinstance(v, int) and v < 1:
            raise ValueError(f"devices must be at least 1 (or auto), got {v}")
        return v

    def hardware(self) -> dict[str, Any]:
        """Lightning ``Trainer`` arguments: where and how to train."""
        return self.model_dump(include={"accelerator", "devices", "strategy", "precision", "num_nodes"})


class TransferSettings(_Strict):
    """Frozen-backbone transfer of a new task onto a trained model (``exotask transfer``)."""

    epochs: int = Field(default=10, ge=1, description="training epochs of the new head (the paper's TC: 10)")
    lr: float | None = Field(default=None, gt=0, description="learning rate of the new head; null = train.lr")
    weight_decay: float | None = Field(default=None, ge=0, description="weight decay of the new head; null ="
                                       " train.weight_decay")
    schedule: Literal["constant", "cosine"] | None = Field(default=None, description="its schedule; null = train.schedule")
    freeze: str = Field(default="all", description="blocks kept fixed: all, none, N (blocks 1..N) or block1,block2,...")
    bn_fixed: bool = Field(default=True, description="keep BatchNorm statistics of frozen blocks fixed")
    train_cycles: int | None = Field(default=5, ge=1, description="gait cycles per class that train (needs contact)")
    train_seconds: float | None = Field(default=None, gt=0, description="seconds per class that train, instead of cycles")
    piece_seconds: float = Field(default=1.0, gt=0, description="length of each contiguous stretch with train_seconds")
    keep_overlap: bool = Field(default=False, description="keep test windows overlapping a training interval (paper)")
    stride: int | None = Field(default=None, ge=1, description="window-end stride of the new task's windows;"
                               " null = the checkpoint's (1: a window at every sample of the few training cycles)")
    contact: ContactSettings = Field(default_factory=ContactSettings, description="how the gait cycles that"
                                     " train_cycles draws are found (transfer and the data-efficiency experiment)")
    calibrate: bool = Field(default=False, description="train the checkpoint's own head of the task further (per-user"
                            " calibration of a head trained on other people) instead of a new head")
    train_windows: Literal["all", "one_class"] = Field(
        default="all", description="all: every window ending in a training interval trains (labelled by its end);"
        " one_class: only those lying wholly in one class (not the ones starting on the previous terrain)")
    augment: AugmentSettings = Field(
        default_factory=AugmentSettings, description="the head's training windows seen through a randomly turned,"
        " re-gained sensor, drawn anew in every epoch (rotate_deg, gain; default off; as train.augment for a fit);"
        " the test and held-back windows are never augmented")
    transitions: int = Field(
        default=0, ge=0, description="class changes made from the training cycles (exotask.data.transitions): behind"
        " every training cycle, this many times, the last window span of a training cycle of another class (drawn at"
        " random), so that windows starting in one class and ending in another train too (a fifth of a walk's"
        " windows span a terrain change); 0: off")
    held_back_cycles: int = Field(
        default=0, ge=0, description="of the train_cycles (or train_seconds pieces) per class, this many are held back"
        " to choose how long the head trains: it trains on the rest for up to `epochs`, the epoch of lowest loss on"
        " the held-back windows is kept as the count, and the head then trains afresh on all of them for that many"
        " epochs; 0: train for `epochs`")

    @model_validator(mode="after")
    def _held_back_leaves_some(self):
        per_class = (pieces_per_class(self.train_seconds, self.piece_seconds) if self.train_seconds is not None
                     else self.train_cycles)
        if self.held_back_cycles and per_class is not None and self.held_back_cycles >= per_class:
            raise ValueError(f"held_back_cycles {self.held_back_cycles} must be below the {per_class} training"
                             " cycles (pieces) per class, so that some train")
        return self


def head_optim(train: TrainSettings, transfer: TransferSettings) -> dict:
    """The optimiser settings of a transferred head: ``train``'s, with ``transfer.lr`` / ``transfer.schedule`` /
    ``transfer.weight_decay`` where set (so a config can pretrain and calibrate with different learning rates)."""
    optim = train.optim()
    if transfer.lr is not None:
        optim["lr"] = transfer.lr
    if transfer.schedule is not None:
        optim["schedule"] = transfer.schedule
    if transfer.weight_decay is not None:
        optim["weight_decay"] = transfer.weight_decay
    return optim


class ExperimentSettings(_Strict):
    """The data-efficiency experiment (``exotask experiment data-efficiency``)."""

    task: str = Field(default="terrain", description="the task learnt from K cycles per class (a task plugin)")
    pretrain_task: str | list[str] = Field(
        default="gait_phase", description="the task (or tasks, trained jointly) Model 1's backbone is pretrained on;"
        " a pretrained head of experiment.task itself is replaced by the new head (Model 1) or the population head")
    protocol: Literal["pooled", "per_subject"] = Field(
        default="pooled", description="pooled: K cycles per class drawn from all the data's people, the rest tests;"
        " per_subject: per-user calibration, for each person K cycles of that person train and the rest of that"
        " person tests, with a backbone pretrained without that person")
    calibration_subjects: list[str] | None = Field(default=None, description="per_subject: the people calibrated"
                                                   " (default: every subject in the data)")
    calibration_folds: int | None = Field(default=None, ge=1, description="per_subject: pretrain one backbone per"
                                          " fold of the calibrated people (consecutive groups in their listed order),"
                                          " without that fold's people; null = one backbone per person")
    pretrain_dir: str | None = Field(default=None, description="where pretrained backbones are written and reused"
                                     " (several experiments can share them); null = <out>/pretrain")

    seeds: list[int] = Field(default=[0, 1, 2, 3, 4], min_length=1)
    cycles: list[int] = Field(default=[5], min_length=1, description="training cycles per class to sweep")
    pretrain_epochs: int = Field(default=20, ge=1, description="GPR pretraining epochs (one model per seed)")
    pretrain_stride: int = Field(default=3, ge=1, description="window-end stride of GPR pretraining")
    pretrain_data_options: dict[str, Any] = Field(
        default_factory=dict, description="reader options merged over data.options for the backbone's pretraining"
        " only (e.g. {side: both}: both legs of the other people train the backbone, the heads still read data.options)")
    curve_windows: int = Field(default=3000, ge=100, description="test windows scored after each epoch for the curves")
    test_lengths: Literal["all", "deployed"] = Field(
        default="all", description="test windows: every window length of each test end (all), or only the one a"
        " deployed model uses, the middle of pipeline.window_seconds (deployed: a third of the cost)")
    pretrain_exclude_subjects: list[str] = Field(default_factory=list, description="subjects kept out of GPR"
                                                 " pretraining (so Model 1's backbone never saw them)")
    models: list[Literal["pretrained", "pretrained_bn", "finetuned", "scratch", "mlp", "population",
                         "population_calibrated", "joint_head", "joint_head_calibrated"]] = Field(
        default=["pretrained", "scratch", "mlp"], min_length=1,
        description="pretrained = Model 1, scratch = Model 2, mlp = Model 3; pretrained_bn and finetuned are"
        " diagnostics; per_subject only: population = Model 1's structure with a head trained on the other people's"
        " labelled windows (no calibration), population_calibrated = that head then trained on the person's K cycles;"
        " joint_head = the backbone's own head of the task when experiment.pretrain_task includes it (trained with"
        " the backbone), joint_head_calibrated = that head then trained on the person's K cycles")
    models_at: dict[str, list[int]] = Field(default_factory=dict, description="the K (of cycles) a model runs at, by"
                                            " model name (e.g. {scratch: [5]}); models not named run at every K")
    population_stride: int = Field(default=4, ge=1, description="population heads: a window every this many samples"
                                   " of the other people's data")
    population_epochs: int = Field(default=10, ge=1, description="population heads: training epochs")


    @property
    def pretrain_tasks(self) -> list[str]:
        """``pretrain_task`` as a list."""
        return [self.pretrain_task] if isinstance(self.pretrain_task, str) else list(self.pretrain_task)

    def runs_at(self, model: str, k: int) -> bool:
        """Whether ``model`` runs at ``k`` training cycles per class."""
        return k in self.models_at.get(model, self.cycles)

    @model_validator(mode="after")
    def _models_at_known(self):
        population = sorted({"population", "population_calibrated"} & set(self.models))
        if population and self.protocol != "per_subject":
            raise ValueError(f"models {', '.join(population)}: population heads need protocol: per_subject")
        if not self.pretrain_tasks or len(set(self.pretrain_tasks)) != len(self.pretrain_tasks):
            raise ValueError(f"pretrain_task: one task or a list of distinct tasks, got {self.pretrain_task}")
        joint = [m for m in ("joint_head", "joint_head_calibrated") if m in self.models]
        if joint and self.task not in self.pretrain_tasks:
            raise ValueError(f"models {', '.join(joint)} use the backbone's own head of '{self.task}': pretrain_task"
                             f" must include it, got {self.pretrain_task}")
        unknown = sorted(set(self.models_at) - set(self.models))
        if unknown:
            raise ValueError(f"models_at names {', '.join(unknown)}, which experiment.models does not run")
        for m, ks in self.models_at.items():
            extra = sorted(set(ks) - set(self.cycles))
            if extra:
                raise ValueError(f"models_at.{m}: {extra} not in experiment.cycles {self.cycles}")
        return self


class ReportSettings(_Strict):
    """What run reports break the test metrics down by."""

    group_by: list[str] = Field(default_factory=lambda: ["terrain"], description="per-sample label columns"
                                " (Recording.labels) to report test metrics per value of (test_by_<label>)")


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
    report: ReportSettings = Field(default_factory=ReportSettings)

    #: where the settings came from (a file path, ``command-line options``), for error messages
    _source: str = PrivateAttr(default="config")

    @property
    def source(self) -> str:
        return self._source

    def __eq__(self, other: object) -> bool:  # the same settings, wherever they were read from
        return isinstance(other, ExotaskConfig) and self.model_dump() == other.model_dump()


def parse_config(data: dict[str, Any] | None, source: str = "config") -> ExotaskConfig:
    """Validate plain settings; errors name ``source`` (a file, ``command-line options``) and every bad field."""
    try:
        config = ExotaskConfig.model_validate(data or {})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, ExotaskConfig)) from None
    config._source = source
    return config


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


def narrow_models_at(experiment: dict[str, Any]) -> dict[str, Any]:
    """A raw ``experiment`` mapping whose ``models_at`` follows its ``models`` and ``cycles`` (as the command line
    names them): entries of models not run are dropped, each entry keeps the K that are run, and an entry left with
    none is dropped (that model then runs at every K given). Unchanged where ``models_at`` is absent."""
    limits = experiment.get("models_at")
    if not isinstance(limits, dict):
        return experiment
    defaults = ExperimentSettings()
    models = experiment.get("models", defaults.models)
    cycles = experiment.get("cycles", defaults.cycles)
    narrowed = {}
    for model, ks in limits.items():
        kept = [k for k in ks if k in cycles] if isinstance(ks, list) else ks
        if model in models and kept:
            narrowed[model] = kept
    return {**experiment, "models_at": narrowed}


def merge_settings(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` on top, nested mappings merged key by key (``{"faults": {"flat_s": 2}}`` changes one
    fault setting, not all of them)."""
    out = dict(base)
    for k, v in extra.items():
        out[k] = merge_settings(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def dump_config(config: ExotaskConfig) -> str:
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
