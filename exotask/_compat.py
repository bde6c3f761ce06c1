"""Import paths of exotask 0.1 that plugins may use, kept for one release (until exotask 0.3).

exotask 0.2 moved its flat modules into layered folders (docs/architecture.md). ``import exotask.task`` and
the other paths ``docs/how-to/write-a-task-plugin.md`` cited still work: a finder serves the module's new home under the old name
and warns once (:class:`ExotaskDeprecationWarning`) naming the new path. Plugins should import from
:mod:`exotask.api`.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

#: old module → new module
MOVED = {
    "exotask.task": "exotask.contracts.task",
    "exotask.registry": "exotask.contracts.registry",
    "exotask.dataset": "exotask.contracts.reader",
    "exotask.options": "exotask.contracts.options",
    "exotask.recording": "exotask.recordings.recording",
    "exotask.csvformat": "exotask.recordings.csvformat",
    "exotask.gaps": "exotask.recordings.gaps",
    "exotask.faults": "exotask.recordings.faults",
    "exotask.cache": "exotask.recordings.cache",
    "exotask.synth": "exotask.recordings.synth",
    "exotask.events": "exotask.gait.contact",
    "exotask.foot_events": "exotask.gait.foot_imu",
    "exotask.metrics": "exotask.model.metrics",
}
REMOVED_IN = "0.3"


class ExotaskDeprecationWarning(DeprecationWarning):
    """An exotask API that still works but will be removed; the message names its replacement."""


class _Alias(importlib.abc.Loader):
    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        return types.ModuleType(spec.name)

    def exec_module(self, module) -> None:
        warnings.warn(f"{module.__name__} moved to {self.new} (and the plugin API to exotask.api); the old path goes"
                      f" away in exotask {REMOVED_IN}", ExotaskDeprecationWarning, stacklevel=2)
        real = importlib.import_module(self.new)
        module.__dict__.update({k: v for k, v in vars(real).items() if not k.startswith("__")})
        module.__doc__ = real.__doc__
        if hasattr(real, "__all__"):
            module.__all__ = real.__all__


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Alias(new))


def install() -> None:
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
