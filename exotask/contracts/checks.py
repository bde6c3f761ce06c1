"""What every plugin class published under an entry point must honour, whatever its contract: being a subclass
of the contract's base, non-empty string class attributes, a name equal to the entry-point name, a pydantic
``Options`` model, and no abstract method left; and :func:`plugin_call`, which turns an exception raised inside
a plugin's method into one line naming the plugin."""

from __future__ import annotations

import inspect
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from pydantic import BaseModel

from ..errors import ExotaskError, PluginError


def class_violations(obj: object, base: type, public_name: str, entry_name: str, attrs: Sequence[str]) -> list[str]:
    """The problems of ``obj`` published as ``entry_name`` under the contract ``base`` (``public_name``: how the
    API names it, e.g. ``exotask.api.Task``); empty when it honours them."""
    if not (inspect.isclass(obj) and issubclass(obj, base)):
        what = f"{getattr(obj, '__module__', None) or type(obj).__module__}.{getattr(obj, '__qualname__', type(obj).__qualname__)}"
        return [f"entry point must name a subclass of {public_name}, got {what}"]
    problems = []
    for attr in attrs:
        value = getattr(obj, attr, None)
        if not isinstance(value, str) or not value:
            problems.append(f"class attribute '{attr}' must be a non-empty string")
    if isinstance(getattr(obj, "name", None), str) and obj.name != entry_name:
        problems.append(f"{base.__name__}.name '{obj.name}' differs from its entry-point name '{entry_name}'")
    if not (inspect.isclass(obj.Options) and issubclass(obj.Options, BaseModel)):
        problems.append("Options must be a pydantic BaseModel subclass")
    if inspect.isabstract(obj):
        problems.append(f"does not implement {', '.join(sorted(getattr(obj, '__abstractmethods__', ())))}")
    return problems


@contextmanager
def plugin_call(task: Any, name: str, method: str, where: str = "") -> Iterator[None]:
    """Run a task plugin's ``method`` (``labels``, ``loss``, ...): an exception it raises (other than exotask's
    own one-line errors) becomes a :class:`~exotask.errors.PluginError` naming the task, its class and the
    method, so that a broken plugin stops a fit with one line instead of a traceback from deep inside it."""
    try:
        yield
    except ExotaskError:
        raise
    except Exception as exc:
        cls = type(task)
        raise PluginError(f"task '{name}' ({cls.__module__}.{cls.__qualname__}) raised {type(exc).__name__} in"
                          f" {method}(){where}: {exc}; the plugin is at fault: fix or update it") from exc
