"""Errors that exotask reports to users as one line (the CLI prints them without a traceback), and the one
formatter that turns a pydantic ``ValidationError`` into such a line."""

from __future__ import annotations

from typing import Any


class ExotaskError(Exception):
    """Base class: the message is complete, one line, and names what was wrong and what was expected."""


class DataError(ExotaskError):
    """A recording or data folder is missing, malformed or unsuitable."""


class ConfigError(ExotaskError):
    """A configuration file or option is invalid."""


class PluginError(ExotaskError):
    """A task plugin is unknown, broken, duplicated or violates the contract."""


class CheckpointError(ExotaskError):
    """A checkpoint cannot be read or does not fit what was asked of it."""


class OutputError(ExotaskError):
    """The file system refused to take an output (no permission, a full disk); the CLI exits 74."""


def os_error_line(exc: OSError) -> str:
    """An ``OSError`` as the start of a one-line message: ``<file>: <the system's reason>``."""
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc}"


class Interrupted(ExotaskError):
    """Ctrl-C stopped a command; the message says what was kept (the CLI exits 130)."""


def _allowed(model: Any, loc: tuple) -> list[str]:
    """Field names allowed at the parent of ``loc`` (walking nested models), for 'unknown field' errors."""
    from pydantic import BaseModel

    parts = list(loc[:-1])
    while parts and model is not None:
        field = model.model_fields.get(str(parts.pop(0)))
        if field is None:
            return []
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            model = ann
            continue
        inner = [a for a in getattr(ann, "__args__", ()) if isinstance(a, type) and issubclass(a, BaseModel)]
        model = inner[0] if inner else None
        if parts:  # dict[str, Model] / list[Model]: the next part is a key or an index
            parts.pop(0)
    return sorted(model.model_fields) if model is not None else []


def _problem(err: dict, model: Any, prefix: str) -> str:
    loc = tuple(err["loc"])
    where = prefix + ".".join(str(p) for p in loc)
    if err["type"] == "extra_forbidden":
        allowed = _allowed(model, loc)
        hint = f"; allowed: {', '.join(allowed)}" if allowed else ""
        return f"unknown field '{where}'{hint}"
    given = err.get("input")
    given_s = f" (got {given!r})" if not isinstance(given, (dict, list)) else ""
    return f"{where}: {err['msg']}{given_s}" if where else f"{err['msg']}{given_s}"


def format_validation_error(exc: Any, source: str, model: Any, prefix: str = "") -> str:
    """One line naming every offending field of a pydantic ``ValidationError``, what was given and what is
    allowed: ``source: problem; problem``."""
    return f"{source}: " + "; ".join(_problem(err, model, prefix) for err in exc.errors())
