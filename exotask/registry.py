"""Plugin discovery through package metadata: task plugins (``exotask.tasks``) and dataset readers
(``exotask.datasets``).

Built-in plugins and third-party ones are found the same way. A plugin that fails to import or violates its
contract is recorded as broken with a one-line reason, and every other plugin keeps working. Two distributions
claiming one name make that name unusable until one is removed, and the error names both.
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from typing import Any, Callable

from .errors import PluginError

ENTRY_POINT_GROUP = "exotask.tasks"  # the task contract (exotask.task) imports torch; only discover() loads it

#: Comma-separated plugin names to ignore (like ``pytest -p no:NAME``), e.g. a broken third-party plugin.
DISABLE_ENV = "EXOTASK_DISABLE_PLUGINS"
#: Older, task-only spelling of :data:`DISABLE_ENV`, still honoured.
DISABLE_TASKS_ENV = "EXOTASK_DISABLE_TASKS"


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

    @property
    def task_class(self) -> Any:
        return self.cls


TaskEntry = PluginEntry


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
            " (see docs/plugins.md)"
        )

    def plugin_class(self, name: str) -> Any:
        return self.get(name).cls

    task_class = plugin_class


TaskRegistry = PluginRegistry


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


def discover_group(group: str, kind: str, check: Callable[[Any, str], list[str]]) -> PluginRegistry:
    """Read every entry point of ``group`` from the installed distributions (and ``*.dist-info`` on sys.path)."""
    disabled = {n.strip() for var in (DISABLE_ENV, DISABLE_TASKS_ENV)
                for n in os.environ.get(var, "").split(",") if n.strip()}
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


def discover(group: str = ENTRY_POINT_GROUP) -> PluginRegistry:
    """The task plugins (entry-point group ``exotask.tasks``)."""
    from .task import contract_violations

    return discover_group(group, "task", contract_violations)
