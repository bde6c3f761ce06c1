"""The settings of the data-efficiency experiment: the ``experiment:`` section of a config, which the core leaves
to this layer (``exotask fit`` and ``exotask transfer`` given such a file ignore it). Validated here, with errors
that name the config's file and the field, like every other setting."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..config import ExotaskConfig
from ..errors import ConfigError, format_validation_error


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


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

    seeds: list[int] = Field(default=[0, 1, 2, 3, 4], min_length=1, description="one few-shot draw (and head initialisation) per seed")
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
    models: list[str] = Field(
        default=["pretrained", "scratch", "mlp"], min_length=1,
        description="registered models (exotask.experiments.models): pretrained = Model 1, scratch = Model 2, mlp ="
        " Model 3; pretrained_bn and finetuned are"
        " diagnostics; per_subject only: population = Model 1's structure with a head trained on the other people's"
        " labelled windows (no calibration), population_calibrated = that head then trained on the person's K cycles;"
        " joint_head = the backbone's own head of the task when experiment.pretrain_task includes it (trained with"
        " the backbone), joint_head_calibrated = that head then trained on the person's K cycles")
    models_at: dict[str, list[int]] = Field(default_factory=dict, description="the K (of cycles) a model runs at, by"
                                            " model name (e.g. {scratch: [5]}); models not named run at every K")
    population_stride: int = Field(default=4, ge=1, description="population heads: a window every this many samples"
                                   " of the other people's data")
    population_epochs: int = Field(default=10, ge=1, description="population heads: training epochs")

    @field_validator("models")
    @classmethod
    def _registered(cls, models: list[str]) -> list[str]:
        from .models import known_model  # the model registry loads lightning: only when a study names models

        for name in models:
            try:
                known_model(name)
            except ConfigError as exc:
                raise ValueError(str(exc)) from None
        return models

    @property
    def pretrain_tasks(self) -> list[str]:
        """``pretrain_task`` as a list."""
        return [self.pretrain_task] if isinstance(self.pretrain_task, str) else list(self.pretrain_task)

    def runs_at(self, model: str, k: int) -> bool:
        """Whether ``model`` runs at ``k`` training cycles per class."""
        return k in self.models_at.get(model, self.cycles)

    @model_validator(mode="after")
    def _models_at_known(self):
        from .models import MODELS

        population = [m for m in self.models if MODELS[m].per_subject]
        if population and self.protocol != "per_subject":
            raise ValueError(f"models {', '.join(population)}: population heads need protocol: per_subject")
        if not self.pretrain_tasks or len(set(self.pretrain_tasks)) != len(self.pretrain_tasks):
            raise ValueError(f"pretrain_task: one task or a list of distinct tasks, got {self.pretrain_task}")
        joint = [m for m in self.models if MODELS[m].joint]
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


def experiment_settings(config: ExotaskConfig) -> ExperimentSettings:
    """The validated ``experiment:`` section of ``config``; errors name the config's file and every bad field."""
    try:
        return ExperimentSettings.model_validate(config.experiment)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, config.source, ExperimentSettings, prefix="experiment.")) from None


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
