"""What every plugin class published under an entry point must honour, whatever its contract: being a subclass
of the contract's base, non-empty string class attributes, a name equal to the entry-point name, a pydantic
``Options`` model, and no abstract method left."""

from __future__ import annotations

import inspect
from typing import Sequence

from pydantic import BaseModel


def class_violations(obj: object, base: type, public_name: str, entry_name: str, attrs: Sequence[str]) -> list[str]:
    """The problems of ``obj`` published as ``entry_name`` under the contract ``base`` (``public_name``: how the
    API names it, e.g. ``exotask.api.Task``); empty when it honours them."""
    if not (inspect.isclass(obj) and issubclass(obj, base)):
        return [f"entry point must name a subclass of {public_name}, got {obj!r}"]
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
