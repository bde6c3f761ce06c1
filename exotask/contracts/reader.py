"""The dataset-reader plugin contract (entry-point group ``exotask.datasets``) and format resolution.

A reader turns a path (a folder or one file) into :class:`~exotask.recordings.recording.Recording` objects. It declares
its ``name`` (``--format NAME``), the file-name ``patterns`` it recognises (so ``--data DIR`` without
``--format`` picks the reader from the files), and its ``Options`` (a pydantic model; ``data.options`` in a
config). Built-ins: ``csv`` (docs/reference/data-format.md) and ``hugadb`` (HuGaDB v1); see docs/how-to/write-a-reader.md.
"""

from __future__ import annotations

import fnmatch
import inspect
from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

from pydantic import BaseModel

from ..errors import DataError
from ..recordings.frame import SensorFrame, framed, split_frame
from ..recordings.recording import Recording
from .options import NoOptions
from .registry import PluginRegistry, discover_readers


class DatasetReader(ABC):
    """Base class of every dataset reader.

    Class attributes: ``name`` (unique, = entry-point name), ``description`` (one line), ``patterns``
    (``fnmatch`` patterns of the file names it reads, e.g. ``("*.csv",)``) and ``Options`` (pydantic model).
    """

    name: ClassVar[str]
    description: ClassVar[str]
    patterns: ClassVar[tuple[str, ...]]
    Options: ClassVar[type[BaseModel]] = NoOptions

    def __init__(self, options: BaseModel | Mapping[str, Any] | None = None):
        if isinstance(options, BaseModel):
            options = options.model_dump()
        frame, own = split_frame(dict(options or {}))
        #: the sensor frame and units (options ``axes``, ``mirror``, ``acc_unit``, ... that every reader takes):
        #: :func:`open_data` maps every recording into the model's frame with it
        self.frame = SensorFrame.model_validate(frame)
        self.options = self.Options.model_validate(own)
        #: recording id → why the reader left it out (faulty sensors, ...); reports show it
        self.excluded: dict[str, str] = {}

    @classmethod
    def matches(cls, file: Path) -> bool:
        """Whether ``file`` is one of this reader's recordings: its name fits ``patterns`` and
        :meth:`recognises` accepts it."""
        return cls.named_like(file) and cls.recognises(file)

    @classmethod
    def named_like(cls, file: Path) -> bool:
        """Whether ``file``'s name fits one of ``patterns`` (whatever its content)."""
        return any(fnmatch.fnmatch(file.name, p) for p in cls.patterns)

    @classmethod
    def recognises(cls, file: Path) -> bool:
        """Optional content check for files whose name fits (default: every one). Keep it cheap."""
        return True

    def files(self, path: Path) -> list[Path]:
        """The files under ``path`` (recursively, sorted) that this reader reads."""
        if path.is_file():
            return [path] if self.matches(path) else []
        return sorted(f for f in path.rglob("*") if f.is_file() and self.matches(f))

    @abstractmethod
    def read(self, path: Path) -> list[Recording]:
        """Every recording under ``path``; problems are one-line :class:`~exotask.errors.DataError` s naming
        the file and line. What the reader found and did (faults, gaps) goes into ``Recording.notes``."""


def reader_violations(obj: object, entry_name: str) -> list[str]:
    if not (inspect.isclass(obj) and issubclass(obj, DatasetReader)):
        return [f"entry point must name a subclass of exotask.api.DatasetReader, got {obj!r}"]
    problems = []
    for attr in ("name", "description"):
        if not isinstance(getattr(obj, attr, None), str) or not getattr(obj, attr):
            problems.append(f"class attribute '{attr}' must be a non-empty string")
    if getattr(obj, "name", None) != entry_name:
        problems.append(f"DatasetReader.name {getattr(obj, 'name', None)!r} differs from its entry-point name '{entry_name}'")
    pats = getattr(obj, "patterns", None)
    if not (isinstance(pats, tuple) and pats and all(isinstance(p, str) for p in pats)):
        problems.append("patterns must be a non-empty tuple of file-name patterns")
    if inspect.isabstract(obj):
        problems.append(f"does not implement {', '.join(sorted(obj.__abstractmethods__))}")
    return problems


def make_reader(registry: PluginRegistry, name: str, options: Mapping[str, Any] | None,
                source: str = "data options") -> DatasetReader:
    return registry.build(name, options, source, prefix="data.options.")


def choose_format(path: Path, registry: PluginRegistry) -> str:
    """The one reader whose patterns match files under ``path``; none or several is an error listing them."""
    if not path.exists():
        raise DataError(f"data folder {path} does not exist")
    files = [path] if path.is_file() else [f for f in path.rglob("*") if f.is_file()]
    found = {}
    for name in registry.names():
        cls = registry.plugin_class(name)
        n = sum(1 for f in files if cls.matches(f))
        if n:
            found[name] = n
    known = ", ".join(f"{n} ({', '.join(registry.plugin_class(n).patterns)})" for n in registry.names())
    if not found:
        # files named like one format's recordings but whose content it does not recognise (a CSV without a
        # required column): that reader reads them, and names the problem in the file
        named = [n for n in registry.names() if any(registry.plugin_class(n).named_like(f) for f in files)]
        if len(named) == 1:
            return named[0]
        raise DataError(f"{path}: no recordings of a known format; formats: {known}")
    if len(found) > 1:
        listing = ", ".join(f"{n} ({c} files)" for n, c in sorted(found.items()))
        raise DataError(f"{path}: ambiguous folder, it holds files of several formats: {listing}; pass --format NAME")
    return next(iter(found))


def open_data(path: str | Path, fmt: str | None = None, options: Mapping[str, Any] | None = None,
              registry: PluginRegistry | None = None, source: str = "data options") -> tuple[list[Recording], DatasetReader]:
    """Recordings under ``path`` and the reader that read them (its ``excluded`` says what it left out)."""
    registry = registry or discover_readers()
    p = Path(path).expanduser()
    name = fmt or choose_format(p, registry)
    if not p.exists():
        raise DataError(f"data folder {p} does not exist")
    reader = make_reader(registry, name, options, source)
    recs = [framed(r, reader.frame) for r in reader.read(p)]
    if not recs:
        why = f"; all {len(reader.excluded)} were excluded (e.g. {next(iter(reader.excluded.values()))})" if reader.excluded else ""
        raise DataError(f"{p}: no readable {name} recordings (patterns {', '.join(reader.patterns)}){why}")
    return recs, reader


def read_data(path: str | Path, fmt: str | None = None, options: Mapping[str, Any] | None = None,
              registry: PluginRegistry | None = None, source: str = "data options") -> tuple[list[Recording], str]:
    """Recordings under ``path`` with the named reader (or the one its files call for); returns the format too."""
    recs, reader = open_data(path, fmt, options, registry, source)
    return recs, reader.name
