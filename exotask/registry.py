"""Task discovery through package metadata (entry-point group ``exotask.tasks``).

Built-in tasks and third-party ones are found the same way. A plugin that fails to import or violates the
contract is recorded as broken with a one-line reason, and every other task keeps working. Two distributions
claiming one name make that name unusable until one is removed, and the error names both.
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points

from .errors import PluginError
from .task import ENTRY_POINT_GROUP, Task, contract_violations

#: Comma-separated task names to ignore (like ``pytest -p no:NAME``), e.g. a broken third-party plugin.
DISABLE_ENV = "EXOTASK_DISABLE_TASKS"


@dataclass(frozen=True)
class TaskEntry:
    """One entry point of the ``exotask.tasks`` group, loaded or not."""

    name: str
    distribution: str
    version: str
    target: str  # "module:attr"
    task_class: type[Task] | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.task_class is not None and self.error is None


@dataclass
class TaskRegistry:
    """The tasks found, by name, plus the broken and conflicting entries."""

    entries: dict[str, TaskEntry] = field(default_factory=dict)
    conflicts: dict[str, list[TaskEntry]] = field(default_factory=dict)
    broken: list[TaskEntry] = field(default_factory=list)

    def names(self) -> list[str]:
        return sorted(self.entries)

    def get(self, name: str) -> TaskEntry:
        if name in self.conflicts:
            owners = " and ".join(f"{e.distribution} {e.version} ({e.target})" for e in self.conflicts[name])
            raise PluginError(f"task '{name}' is claimed by both {owners}; uninstall one of them")
        if name in self.entries:
            return self.entries[name]
        for e in self.broken:
            if e.name == name:
                raise PluginError(f"task '{name}' from {e.distribution} {e.version} is broken: {e.error}")
        known = self.names()
        close = difflib.get_close_matches(name, known, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        listing = ", ".join(known) if known else "none (is exotask installed with its plugins?)"
        raise PluginError(
            f"unknown task '{name}' in entry-point group '{ENTRY_POINT_GROUP}'; known: {listing}{hint}"
            " (see `exotask tasks`, docs/plugins.md)"
        )

    def task_class(self, name: str) -> type[Task]:
        entry = self.get(name)
        assert entry.task_class is not None
        return entry.task_class


def _load(ep: EntryPoint) -> TaskEntry:
    dist = getattr(ep, "dist", None)
    dist_name = dist.metadata["Name"] if dist is not None else "?"
    dist_version = dist.version if dist is not None else "?"
    base = dict(name=ep.name, distribution=dist_name, version=dist_version, target=ep.value)
    try:
        obj = ep.load()
    except Exception as exc:  # a broken plugin must never take the others down
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return TaskEntry(**base, error=f"import failed: {reason}")
    problems = contract_violations(obj, ep.name)
    if problems:
        return TaskEntry(**base, error="; ".join(problems))
    try:
        obj()  # default options must validate: the listing and checks instantiate it
    except Exception as exc:
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return TaskEntry(**base, error=f"cannot be built with default options: {reason}")
    return TaskEntry(**base, task_class=obj)


def discover(group: str = ENTRY_POINT_GROUP) -> TaskRegistry:
    """Read every entry point of ``group`` from the installed distributions (and ``*.dist-info`` on sys.path)."""
    disabled = {n.strip() for n in os.environ.get(DISABLE_ENV, "").split(",") if n.strip()}
    reg = TaskRegistry()
    claims: dict[str, list[TaskEntry]] = {}
    for ep in entry_points(group=group):
        if ep.name in disabled:
            continue
        entry = _load(ep)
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
