"""The one task resolver: a task name, the run's config and the registry give the task instance with its
validated options, its attach block and loss weight, and the record a checkpoint keeps of it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..config import ExotaskConfig, HeadRecipe, TaskSettings
from ..contracts.registry import PluginRegistry
from ..contracts.task import Task
from ..errors import ConfigError, PluginError


@dataclass(frozen=True)
class ResolvedTask:
    """A task ready to be built into a model."""

    name: str
    task: Task
    attach: str
    loss_weight: float
    window_scale: bool
    distribution: str
    version: str
    target: str
    calibration: HeadRecipe | None = None  # how `exotask calibrate` trains it further (tasks.<name>.calibration)

    def record(self) -> dict[str, Any]:
        """What a checkpoint stores of the task (``exotask.tasks`` entry in its description)."""
        return {"attach": self.attach, "loss_weight": float(self.loss_weight), "window_scale": self.window_scale,
                "options": self.task.options.model_dump(mode="json"), "distribution": self.distribution,
                "version": self.version, "class": self.target,
                **({"calibration": self.calibration.model_dump(mode="json")} if self.calibration else {})}

    def settings(self) -> TaskSettings:
        """The resolved settings, as a run's saved config lists them."""
        return TaskSettings(attach=self.attach, loss_weight=self.loss_weight, window_scale=self.window_scale,
                            options=self.task.options.model_dump(mode="json"), calibration=self.calibration)


def resolve_task(config: ExotaskConfig, name: str, registry: PluginRegistry) -> ResolvedTask:
    """Task ``name`` with the options, attach block and loss weight ``config.tasks.<name>`` gives (defaults:
    the plugin's); bad options are one line naming the config's source."""
    entry = registry.get(name)
    ts = config.tasks.get(name) or TaskSettings()
    task = registry.build(name, ts.options, config.source, prefix=f"tasks.{name}.options.")
    return ResolvedTask(name, task, ts.attach or entry.cls.attach, ts.loss_weight, ts.window_scale, entry.distribution,
                        entry.version, entry.target, ts.calibration)


def resolve_tasks(config: ExotaskConfig, names: Sequence[str], registry: PluginRegistry) -> dict[str, ResolvedTask]:
    if not names:
        raise ConfigError("no task given; use --tasks NAME[,NAME...] (see `exotask tasks`)")
    return {n: resolve_task(config, n, registry) for n in names}


def require_tasks(names: Sequence[str], registry: PluginRegistry, who: str) -> None:
    """One line naming the first task plugin ``who`` needs that is not usable here (missing or broken)."""
    for name in names:
        try:
            registry.get(name)
        except PluginError as exc:
            raise PluginError(f"{who} needs the task plugin '{name}': {exc}") from None
