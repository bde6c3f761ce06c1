"""Plugin discovery through package metadata: task plugins (``exotask.tasks``), dataset readers
(``exotask.datasets``) and loss-weighting strategies (``exotask.weightings``).

Built-in plugins and third-party ones are found the same way. A plugin that fails to import or violates its
contract is recorded as broken with a one-line reason, and every other plugin keeps working. Two distributions
claiming one name make that name unusable until one is removed, and the error names both. Plugins are built
by name in one place (:meth:`PluginRegistry.build`), which validates their options.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from ..errors import ConfigError, PluginError, format_validation_error

#: entry-point group of task plugins (the contract is :class:`exotask.contracts.task.Task`)
TASKS_GROUP = "exotask.tasks"
#: entry-point group of dataset readers (the contract is :class:`exotask.contracts.reader.DatasetReader`)
DATASETS_GROUP = "exotask.datasets"
#: entry-point group of loss-weighting strategies (the contract is :class:`exotask.contracts.weighting.LossWeighting`)
WEIGHTINGS_GROUP = "exotask.weightings"
#: entry-point group of gait-phase estimators exotask does not train (the contract is
#: :class:`exotask.contracts.estimator.PhaseEstimator`)
ESTIMATORS_GROUP = "exotask.estimators"

#: Per group: the environment variable listing plugin names to ignore (comma-separated, like
#: ``pytest -p no:NAME``), e.g. a broken third-party plugin that cannot be uninstalled.
DISABLE_ENV = {TASKS_GROUP: "EXOTASK_DISABLE_TASKS", DATASETS_GROUP: "EXOTASK_DISABLE_READERS",
               WEIGHTINGS_GROUP: "EXOTASK_DISABLE_WEIGHTINGS", ESTIMATORS_GROUP: "EXOTASK_DISABLE_ESTIMATORS"}


@dataclass(frozen=True)
class PluginEntry:
    """One entry point of a plugin group, loaded or not."""

    name: str
    distribution: str
    version: str
    target: str  # "module:attr"
    cls: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.cls is not None and self.error is None


@dataclass
class PluginRegistry:
    """The plugins of one group found, by name, plus the broken and conflicting entries."""

    group: str
    kind: str  # "task", "data format"
    entries: dict[str, PluginEntry] = field(default_factory=dict)
    conflicts: dict[str, list[PluginEntry]] = field(default_factory=dict)
    broken: list[PluginEntry] = field(default_factory=list)

    def names(self) -> list[str]:
        return sorted(self.entries)

    def get(self, name: str) -> PluginEntry:
        """The entry of ``name``; unknown, broken or conflicting names are one-line :class:`PluginError` s."""
        if name in self.conflicts:
            owners = " and ".join(f"{e.distribution} {e.version} ({e.target})" for e in self.conflicts[name])
            raise PluginError(f"{self.kind} '{name}' is claimed by both {owners}; uninstall one of them")
        if name in self.entries:
            return self.entries[name]
        for e in self.broken:
            if e.name == name:
                raise PluginError(f"{self.kind} '{name}' from {e.distribution} {e.version} is broken: {e.error}")
        known = self.names()
        close = difflib.get_close_matches(name, known, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        listing = ", ".join(known) if known else "none (is exotask installed with its plugins?)"
        raise PluginError(
            f"unknown {self.kind} '{name}' in entry-point group '{self.group}'; known: {listing}{hint}"
            " (see docs/how-to/write-a-task-plugin.md)"
        )

    def plugin_class(self, name: str) -> Any:
        return self.get(name).cls

    def build(self, name: str, options: Mapping[str, Any] | None, source: str, prefix: str = "",
              args: tuple = ()) -> Any:
        """An instance of plugin ``name`` with validated ``options`` (``cls(*args, options)``; a loss weighting
        takes its task names first); invalid options are one line naming ``source`` (a config file,
        ``command-line options``, a checkpoint) and the field under ``prefix``."""
        cls = self.plugin_class(name)
        from pydantic import ValidationError

        try:
            return cls(*args, dict(options or {}))
        except ValidationError as exc:
            from ..recordings.frame import SensorFrame  # every reader's frame options (contracts/reader.py)

            model = SensorFrame if exc.title == SensorFrame.__name__ else cls.Options
            raise ConfigError(format_validation_error(exc, source, model, prefix=prefix)) from None


def _reason(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".splitlines()[0]


def _load(ep: EntryPoint, check: Callable[[Any, str], list[str]]) -> PluginEntry:
    dist = getattr(ep, "dist", None)
    base = dict(name=ep.name, distribution=dist.metadata["Name"] if dist is not None else "?",
                version=dist.version if dist is not None else "?", target=ep.value)
    try:
        obj = ep.load()
    except Exception as exc:  # a broken plugin must never take the others down
        return PluginEntry(**base, error=f"import failed: {_reason(exc)}")
    problems = check(obj, ep.name)
    if problems:
        return PluginEntry(**base, error="; ".join(problems))
    try:
        obj()  # default options must validate: listings and checks instantiate it
    except Exception as exc:
        return PluginEntry(**base, error=f"cannot be built with default options: {_reason(exc)}")
    return PluginEntry(**base, cls=obj)


def disabled_names(group: str) -> set[str]:
    """Names listed in the group's disable variable (:data:`DISABLE_ENV`)."""
    var = DISABLE_ENV.get(group)
    return {n.strip() for n in os.environ.get(var, "").split(",") if n.strip()} if var else set()


def discover_group(group: str, kind: str, check: Callable[[Any, str], list[str]]) -> PluginRegistry:
    """Read every entry point of ``group`` from the installed distributions (and ``*.dist-info`` on sys.path)."""
    disabled = disabled_names(group)
    reg = PluginRegistry(group, kind)
    claims: dict[str, list[PluginEntry]] = {}
    for ep in entry_points(group=group):
        if ep.name in disabled:
            continue
        entry = _load(ep, check)
        if entry.ok:
            claims.setdefault(entry.name, []).append(entry)
        else:
            reg.broken.append(entry)
    for name, owners in claims.items():
        if len({(e.distribution, e.target) for e in owners}) > 1:
            reg.conflicts[name] = owners
        else:
            reg.entries[name] = owners[0]
    return reg


def discover_tasks() -> PluginRegistry:
    """The task plugins (entry-point group ``exotask.tasks``)."""
    from .task import contract_violations

    return discover_group(TASKS_GROUP, "task", contract_violations)


def discover_readers() -> PluginRegistry:
    """The dataset readers (entry-point group ``exotask.datasets``); imports no torch."""
    from .reader import reader_violations

    return discover_group(DATASETS_GROUP, "data format", reader_violations)


def discover_weightings() -> PluginRegistry:
    """The loss-weighting strategies (entry-point group ``exotask.weightings``)."""
    from .weighting import weighting_violations

    return discover_group(WEIGHTINGS_GROUP, "loss weighting", weighting_violations)


def discover_estimators() -> PluginRegistry:
    """The gait-phase estimators exotask does not train (entry-point group ``exotask.estimators``); no torch."""
    from .estimator import estimator_violations

    return discover_group(ESTIMATORS_GROUP, "phase estimator", estimator_violations)
