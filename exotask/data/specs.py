"""Typed split specifications: how a model's test windows were chosen, validated once and dispatched by type.

A split travels in checkpoints and ``metrics.json`` as plain JSON (``{"kind": "random", "seed": 0, ...}``);
:data:`SplitSpec` is the pydantic discriminated union that reads it back (:func:`parse_split`), and each kind
knows how to cut its split from a window set (``make``) and how to describe itself (``describe``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from ..errors import CheckpointError, format_validation_error
from ..gait.contact import ContactSettings
from .fewshot import fewshot_split
from .splits import Split


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    def record(self) -> dict[str, Any]:
        """The plain JSON form stored in checkpoints and results (unset optional fields are left out)."""
        return self.model_dump(mode="json", exclude_none=True)


class RandomSplit(_Spec):
    """The paper's random split over window ends (copies of one window stay together)."""

    kind: Literal["random"] = "random"
    seed: int = 0
    test_fraction: float = 0.1
    val_fraction: float = 0.1

    def make(self, windows, task: str | None = None) -> tuple[Split, int]:
        return windows.split("random", self.test_fraction, self.val_fraction, self.seed), 0

    def describe(self) -> str:
        return "random split"


class GroupSplit(_Spec):
    """Whole recordings (sessions) or subjects per part; with ``folds``, leave-groups-out fold ``fold``."""

    kind: Literal["recording", "subject"]
    seed: int = 0
    test_fraction: float = 0.1
    val_fraction: float = 0.1
    folds: int | None = None
    fold: int | None = None
    test_subjects: list[str] | None = None  # kind subject: exactly these people test
    val_subjects: list[str] | None = None

    def make(self, windows, task: str | None = None) -> tuple[Split, int]:
        return windows.split(self.kind, self.test_fraction, self.val_fraction, self.seed, self.folds,
                             self.fold or 0, self.test_subjects, self.val_subjects), 0

    def describe(self) -> str:
        fold = f", fold {(self.fold or 0) + 1}/{self.folds}" if self.folds else ""
        named = f", test subjects {', '.join(self.test_subjects)}" if self.test_subjects else ""
        return f"{self.kind} split{fold}{named}"


def pieces_per_class(train_seconds: float, piece_seconds: float) -> int:
    """How many ``piece_seconds`` stretches per class ``train_seconds`` asks for (at least one)."""
    return max(int(np.ceil(train_seconds / piece_seconds)), 1)


class FewShotSplit(_Spec):
    """K gait cycles (``by: cycles``) or S seconds in ``piece_seconds`` stretches (``by: seconds``) per class
    train, for classification tasks; in all, for tasks without classes. The rest tests."""

    kind: Literal["few-shot"] = "few-shot"
    by: Literal["cycles", "seconds"]
    seconds: float | None = None
    piece_seconds: float | None = None
    per_class: int = Field(ge=1)
    seed: int = 0
    keep_overlap: bool = False
    contact: ContactSettings | None = None
    train_windows: Literal["one_class"] | None = None  # None: every window ending in a training interval
    held_back: int = Field(default=0, ge=0)  # of the per_class intervals: held back (the split's val part)

    @model_validator(mode="after")
    def _some_train(self):
        if self.held_back >= self.per_class:
            raise ValueError(f"held_back {self.held_back} of {self.per_class} intervals per class leaves none to train")
        return self

    def record(self) -> dict[str, Any]:
        """As :meth:`_Spec.record`; ``held_back`` only where some intervals were held back (0.1's records stay)."""
        return self.model_dump(mode="json", exclude_none=True, exclude={"held_back"} if not self.held_back else None)

    @classmethod
    def of(cls, train_cycles: int | None, train_seconds: float | None, piece_seconds: float, seed: int,
           keep_overlap: bool, contact: ContactSettings, train_windows: str = "all", held_back: int = 0) -> "FewShotSplit":
        """The spec for K cycles (``train_cycles``) or S seconds (``train_seconds``, which wins when given);
        ``train_windows``: ``all`` or ``one_class`` (:func:`exotask.data.fewshot.split_by_intervals`);
        ``held_back``: that many of the K intervals per class form the val part (they choose the epochs)."""
        train_windows = None if train_windows == "all" else train_windows
        if train_seconds is not None:
            return cls(by="seconds", seconds=float(train_seconds), piece_seconds=piece_seconds,
                       per_class=pieces_per_class(train_seconds, piece_seconds),
                       seed=seed, keep_overlap=keep_overlap, train_windows=train_windows, held_back=held_back)
        return cls(by="cycles", per_class=int(train_cycles), seed=seed, keep_overlap=keep_overlap, contact=contact,
                   train_windows=train_windows, held_back=held_back)

    def make(self, windows, task: str | None = None) -> tuple[Split, int]:
        if task is None:
            raise ValueError("a few-shot split is drawn for one task")
        return fewshot_split(windows, task, self)

    def describe(self, classes: bool = True) -> str:
        each = "per class" if classes else "in all"
        amount = (f"{self.per_class} gait cycles {each}" if self.by == "cycles"
                  else f"{self.seconds:g} s {each} in {self.piece_seconds:g}-s stretches")
        overlap = "kept (the paper's protocol)" if self.keep_overlap else "excluded"
        pure = "; only windows lying wholly in one class train" if self.train_windows == "one_class" else ""
        held = (f"; {self.held_back} of them {each} held back to choose the epochs, then all train"
                if self.held_back else "")
        return f"{amount} (seed {self.seed}); test windows overlapping a training interval {overlap}{pure}{held}"


class AllWindows(_Spec):
    """Every labelled window tests (evaluation on new data)."""

    kind: Literal["all"] = "all"

    def make(self, windows, task: str | None = None) -> tuple[Split, int]:
        none = np.zeros(0, dtype=np.int64)
        return Split("all", none, none, np.arange(windows.ends.size)), 0

    def describe(self) -> str:
        return "every window"


SplitSpec = Annotated[Union[RandomSplit, GroupSplit, FewShotSplit, AllWindows], Field(discriminator="kind")]
_ADAPTER: TypeAdapter = TypeAdapter(SplitSpec)


def parse_split(record: dict[str, Any], source: str = "checkpoint") -> RandomSplit | GroupSplit | FewShotSplit | AllWindows:
    """A split spec from its plain JSON form; an unknown or malformed record is one line naming ``source``."""
    try:
        return _ADAPTER.validate_python(record)
    except ValidationError as exc:
        raise CheckpointError(format_validation_error(exc, f"{source}: split", None)) from None
