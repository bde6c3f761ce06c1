"""Validated run configuration (pydantic); YAML files in ``configs/``.

The settings layer: it gathers the settings models of every layer (recordings, data, model) into one
:class:`ExotaskConfig`. Unknown or invalid fields are errors that name the file, every offending field and what
is allowed (:func:`exotask.errors.format_validation_error`).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from ._compat import ExotaskDeprecationWarning
from .data.augment import AugmentSettings
from .data.pipeline import PipelineSettings
from .data.specs import FewShotSpec, GroupSplit, RandomSplit
from .errors import ConfigError, format_validation_error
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


class SplitSettings(_Strict):
    kind: Literal["random", "recording", "subject"] = Field(
        default="random", description="random: over window ends (the paper's 9:1); recording/subject: by group"
    )
    test_fraction: float = Field(default=0.1, gt=0, lt=1, description="the fraction of windows (random) or groups (recording, subject) that test")
    val_fraction: float = Field(default=0.1, ge=0, lt=1, description="of what remains after the test part")
    folds: int | None = Field(default=None, ge=2, description="recording/subject splits: partition the groups into"
                              " this many folds and test on fold `fold` (leave-groups-out cross-validation)")
    fold: int = Field(default=0, ge=0, description="with folds: which fold tests (0 … folds-1)")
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

    batch_size: int = Field(default=128, ge=1, description="windows per training batch")
    epochs: int = Field(default=20, ge=1, description="training epochs of a fit")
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


class HeadRecipe(_Strict):
    """How a head trains on a trained model's blocks (``transfer.head``): the new head of ``exotask transfer``, a
    head calibrated further, every model of the data-efficiency experiment. Stored in the checkpoint beside the head
    it made (``tasks.<name>.recipe``, with the attach block it read, the blocks it kept frozen, its optimiser settings
    and the epochs it trained). The attach block is set per task (``tasks.<name>.attach``), like a fit's heads."""

    method: Literal["train", "offset"] = Field(
        default="train", description="train: the head's weights train as the keys below say; offset: nothing trains,"
        " the task's Task.remove_offset folds the head's constant error on the training windows into its output layer"
        " (gait phase: its lead; a classifier: one shift per class logit; of the keys below only stride is read;"
        " only a head calibrated further, transfer.calibrate)")
    epochs: int = Field(default=10, ge=1, description="training epochs of the head (the paper's TC: 10)")
    lr: float | None = Field(default=None, gt=0, description="learning rate of the head; null = train.lr")
    weight_decay: float | None = Field(default=None, ge=0, description="weight decay of the head; null ="
                                       " train.weight_decay")
    schedule: Literal["constant", "cosine"] | None = Field(default=None, description="its schedule; null = train.schedule")
    freeze: str = Field(default="all", description="blocks kept fixed: all, none, N (blocks 1..N) or block1,block2,...")
    bn_fixed: bool = Field(default=True, description="keep BatchNorm statistics of frozen blocks fixed")
    stride: int | None = Field(default=None, ge=1, description="window-end stride of the new task's windows;"
                               " null = the checkpoint's (1: a window at every sample of the few training cycles)")
    augment: AugmentSettings = Field(
        default_factory=AugmentSettings, description="the head's training windows seen through a randomly turned,"
        " re-gained sensor, drawn anew in every epoch (rotate_deg, gain; default off; as train.augment for a fit);"
        " the test and held-back windows are never augmented")
    transitions: int = Field(
        default=0, ge=0, description="class changes made from the training cycles (exotask.data.transitions): behind"
        " every training cycle, this many times, the last window span of a training cycle of another class (drawn at"
        " random), so that windows starting in one class and ending in another train too (a fifth of a walk's"
        " windows span a terrain change); 0: off")

    @classmethod
    def of_record(cls, record: dict[str, Any] | None) -> HeadRecipe:
        """A recipe a checkpoint stored (its keys of this exotask's recipe; an empty or missing one: the defaults)."""
        return cls.model_validate({k: v for k, v in (record or {}).items() if k in cls.model_fields})

    def optim(self, train: OptimSettings) -> dict[str, Any]:
        """The head's optimiser settings: ``train``'s, with this recipe's ``lr`` / ``schedule`` / ``weight_decay``
        where set (so a config can pretrain and calibrate with different learning rates)."""
        optim = train.optim()
        optim.update({k: v for k, v in (("lr", self.lr), ("schedule", self.schedule),
                                        ("weight_decay", self.weight_decay)) if v is not None})
        return optim


class TaskSettings(_Strict):
    attach: str | None = Field(default=None, description="backbone block the head reads; null = the plugin's default")
    loss_weight: float = Field(default=1.0, ge=0, description="weight of this task's loss in the sum")
    options: dict[str, Any] = Field(default_factory=dict, description="the plugin's own options (its Options model)")
    window_scale: bool = Field(default=False, description="also hand the head each window's per-channel minimum and"
                               " maximum before min–max scaling (the offset and range the scaling removes)")
    calibration: HeadRecipe | None = Field(
        default=None, description="how `exotask calibrate` trains this head further for a new wearer or lab, stored"
        " beside the head by the fit or transfer that makes it (its keys as transfer.head's, the defaults of those"
        " not given); null = transfer.head")

    @classmethod
    def of_record(cls, record: dict[str, Any]) -> TaskSettings:
        """The settings a checkpoint's task record (``exotask.tasks.<name>``) was trained with."""
        return cls(attach=record["attach"], loss_weight=record["loss_weight"], options=record["options"],
                   window_scale=record.get("window_scale", False),
                   calibration=HeadRecipe.of_record(record["calibration"]) if record.get("calibration") else None)


#: the keys of the one flat ``transfer`` section of exotask 0.2 and where they live now
FLAT_TRANSFER = {"epochs": "head", "lr": "head", "weight_decay": "head", "schedule": "head", "freeze": "head",
                 "bn_fixed": "head", "stride": "head", "augment": "head", "transitions": "head",
                 "train_cycles": "shots.cycles", "train_seconds": "shots.seconds", "piece_seconds": "shots",
                 "keep_overlap": "shots", "contact": "shots", "train_windows": "shots.windows",
                 "held_back_cycles": "shots.held_back"}


def flat_transfer_keys(raw: Any) -> list[str]:
    """The keys of a raw ``transfer`` section written in exotask 0.2's flat layout."""
    return [k for k in raw if k in FLAT_TRANSFER] if isinstance(raw, dict) else []


def nested_transfer(raw: dict[str, Any]) -> dict[str, Any]:
    """A raw ``transfer`` section with exotask 0.2's flat keys moved into ``head`` and ``shots``; a flat key wins
    over the nested one it names (they came from the same file or the same ``--set``), a null one is not given
    (0.2 wrote ``train_cycles: null`` beside ``train_seconds``)."""
    flat = flat_transfer_keys(raw)
    if not flat:
        return raw
    out = {k: v for k, v in raw.items() if k not in flat}
    head, shots = dict(out.get("head") or {}), dict(out.get("shots") or {})
    for key in flat:
        if raw[key] is None:
            continue
        section, _, name = FLAT_TRANSFER[key].partition(".")
        (head if section == "head" else shots)[name or key] = raw[key]
    if raw.get("train_seconds") is not None:  # seconds win over cycles, as in 0.2
        shots["by"] = "seconds"
    elif raw.get("train_cycles") is not None:
        shots["by"] = "cycles"
        shots.pop("seconds", None)
    return {**out, "head": head, "shots": shots}


def upgrade_settings(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Plain settings with an older layout's keys moved where they live now, with a deprecation warning that names
    ``source`` (a file, ``--set``) and each moved key. Each layer of settings is upgraded before it is merged over
    the last, so a later layer wins whichever layout either is written in."""
    flat = flat_transfer_keys(data.get("transfer"))
    if not flat:
        return data
    moved = ", ".join(f"transfer.{k} -> transfer.{FLAT_TRANSFER[k]}" + ("" if "." in FLAT_TRANSFER[k] else f".{k}")
                      for k in flat)
    warnings.warn(f"{source}: the transfer settings are grouped into transfer.head and transfer.shots ({moved});"
                  " the flat keys are still read, until exotask 0.4", ExotaskDeprecationWarning, stacklevel=3)
    return {**data, "transfer": nested_transfer(data["transfer"])}


class TransferSettings(_Strict):
    """A head trained on a trained model (``exotask transfer``): how it trains (``head``), which windows train it
    (``shots``), and whether it starts from the model's own head of the task (``calibrate``)."""

    head: HeadRecipe = Field(default_factory=HeadRecipe, description="how the head trains")
    shots: FewShotSpec = Field(default_factory=FewShotSpec, description="which windows train it (K gait cycles or S"
                               " seconds per class, or every labelled window balanced); the rest tests")
    calibrate: bool = Field(default=False, description="train the checkpoint's own head of the task further (per-user"
                            " calibration of a head trained on other people) instead of a new head")

    @model_validator(mode="before")
    @classmethod
    def _from_flat(cls, value: Any) -> Any:
        """exotask 0.2's flat keys (``transfer.epochs``, ``transfer.train_cycles``, ...) read into ``head`` and
        ``shots`` (:func:`nested_transfer`)."""
        return nested_transfer(value) if isinstance(value, dict) else value


class ReportSettings(_Strict):
    """What run reports break the test metrics down by."""

    group_by: list[str] | None = Field(default=None, description="per-sample label columns (Recording.labels) to"
                                       " report test metrics per value of (test_by_<label>); null: every label"
                                       " column of the data")


class ExotaskConfig(_Strict):
    """A run's settings, one section per layer (the presets in ``configs/`` say which to change for what)."""

    seed: int = Field(default=0, description="the seed of splits, initial weights, shuffling and few-shot draws")
    tasks: dict[str, TaskSettings] = Field(default_factory=dict, description="per task name: its attach block,"
                                           " loss weight and plugin options (a task not named: the plugin's defaults)")
    data: DataSettings = Field(default_factory=DataSettings, description="the recordings: a folder and its reader, or the built-in synthetic set")
    pipeline: PipelineSettings = Field(default_factory=PipelineSettings, description="windows: their lengths, resampling, stride and normalisation")
    backbone: BackboneSpec = Field(default_factory=BackboneSpec, description="the shared 1-D CNN: its input and blocks (the paper's Table 1 by default)")
    split: SplitSettings = Field(default_factory=SplitSettings, description="how windows are split into train, validation and test")
    train: TrainSettings = Field(default_factory=TrainSettings, description="how a fit trains: optimiser, epochs, batches, hardware, trackers")
    transfer: TransferSettings = Field(default_factory=TransferSettings, description="how `exotask transfer` trains a head on a trained model")
    report: ReportSettings = Field(default_factory=ReportSettings, description="what reports break the test metrics down by")
    experiment: dict[str, Any] = Field(default_factory=dict, description="the settings of a study (`exotask"
                                       " experiment ...`), read and validated by the experiments layer")

    #: where the settings came from (a file path, ``command-line options``), for error messages
    _source: str = PrivateAttr(default="config")

    @property
    def source(self) -> str:
        return self._source

    def __eq__(self, other: object) -> bool:  # the same settings, wherever they were read from
        return isinstance(other, ExotaskConfig) and self.model_dump() == other.model_dump()


def parse_config(data: dict[str, Any] | None, source: str = "config") -> ExotaskConfig:
    """Validate plain settings; errors name ``source`` (a file, ``command-line options``) and every bad field.
    Settings in exotask 0.2's flat ``transfer`` layout still work, with a warning naming the new keys."""
    return stored_config(upgrade_settings(data or {}, source), source)


def stored_config(data: dict[str, Any] | None, source: str = "config") -> ExotaskConfig:
    """:func:`parse_config` of settings written by exotask itself (a checkpoint's, a run folder's): older layouts
    are read without a warning, the user did not write them."""
    try:
        config = ExotaskConfig.model_validate(data or {})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, ExotaskConfig)) from None
    config._source = source
    return config


#: the key of a config file that names the file it is written over (mmengine's ``_base_``)
BASE_KEY = "base"


def read_settings(path: str | os.PathLike, chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A YAML config file's settings as plain data, written over the file its ``base:`` names (a path relative to
    the file), merged key by key exactly as ``--set`` merges (:func:`merge_settings`). A missing file, a base that
    does not exist, a circular chain of bases and a file that is not a mapping are one-line errors."""
    p = Path(path)
    if not p.is_file():
        if chain:
            raise ConfigError(f"{chain[-1]}: base: {p} does not exist")
        raise ConfigError(f"config file {p} does not exist")
    if p.resolve() in {c.resolve() for c in chain}:
        raise ConfigError(f"{chain[0]}: circular base: " + " -> ".join(str(c) for c in (*chain, p)))
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{p}{line}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of settings at the top level, got {type(data).__name__}")
    base = data.pop(BASE_KEY, None)
    data = upgrade_settings(data, str(p))
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(f"{p}: base: expected the path of the config file this one is written over, got {base!r}")
    return merge_settings(read_settings(p.parent / base, (*chain, p)), data)


def load_config(path: str | os.PathLike | None) -> ExotaskConfig:
    """Read a YAML config (None = all defaults), over its ``base:`` if it names one (:func:`read_settings`)."""
    if path is None:
        return ExotaskConfig()
    return parse_config(read_settings(path), str(path))


def merge_settings(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` on top, nested mappings merged key by key (``{"faults": {"flat_s": 2}}`` changes one
    fault setting, not all of them)."""
    out = dict(base)
    for k, v in extra.items():
        out[k] = merge_settings(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def dump_config(config: ExotaskConfig) -> str:
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
