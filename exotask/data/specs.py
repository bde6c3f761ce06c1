"""Typed split specifications: how a model's test windows were chosen, validated once and dispatched by type.

A split travels in checkpoints and ``metrics.json`` as plain JSON (``{"kind": "random", "seed": 0, ...}``);
:data:`SplitSpec` is the pydantic discriminated union that reads it back (:func:`parse_split`), and each kind
knows how to cut its split from a window set (``make``) and how to describe itself (``describe``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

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


class FewShotSpec(BaseModel):
    """Which windows train a new head (``transfer.shots``): K gait cycles per class (``by: cycles``; needs foot
    contact), S seconds per class in contiguous stretches (``by: seconds``; no foot sensor needed), or as many
    labelled windows of every class as its rarest class has (``by: balanced``: a head trained on a whole
    population). A task without classes draws its K cycles or S seconds in all. The rest of the data tests (with
    ``balanced``: nothing; the head is tested on other data). :meth:`split` makes the seeded split it asks for."""

    model_config = ConfigDict(extra="forbid")

    by: Literal["cycles", "seconds", "balanced"] | None = Field(
        default=None, description="cycles, seconds or balanced (default: seconds when"
        " seconds is given, else cycles)")
    cycles: int = Field(default=5, ge=1, description="by cycles: the gait cycles per class that train")
    seconds: float | None = Field(default=None, gt=0, description="by seconds: the seconds per class that train")
    piece_seconds: float = Field(default=1.0, gt=0, description="by seconds: the length of each stretch")
    held_back: int = Field(
        default=0, ge=0, description="of the cycles (stretches) per class, this many are held back to choose how long"
        " the head trains: it trains on the rest, the epoch of lowest loss on the held-back windows is kept as the"
        " count, and the head then trains afresh on all of them for that many epochs (a head calibrated further"
        " competes as it came: 0 epochs, kept unchanged, when no epoch beats it there); 0: train for head.epochs")
    keep_overlap: bool = Field(default=False, description="keep test windows overlapping a training interval"
                               " (the paper's protocol); excluded by default")
    spread_over: str | None = Field(
        default=None, description="a task without classes (gait phase): draw its K cycles (stretches) as evenly"
        " over the values of this per-sample label of the recordings as they go, e.g. terrain: a calibration walk"
        " that covers each terrain (only intervals lying wholly in one value); none: drawn from all")
    windows: Literal["all", "one_class"] = Field(
        default="all", description="all: every window ending in a training interval trains (labelled by its end);"
        " one_class: only those lying wholly in one class (not the ones starting on the previous terrain)")
    contact: ContactSettings = Field(default_factory=ContactSettings, description="how the gait cycles that"
                                     " by: cycles draws are found")

    @model_validator(mode="after")
    def _consistent(self) -> FewShotSpec:
        if self.by is None:
            self.by = "seconds" if self.seconds is not None else "cycles"
        if self.by == "seconds" and self.seconds is None:
            raise ValueError("by: seconds needs seconds (the seconds per class that train)")
        per_class = self.per_class()
        if self.held_back and per_class is None:
            raise ValueError("held_back needs by: cycles or seconds (a balanced draw has no intervals to hold back)")
        if self.spread_over and per_class is None:
            raise ValueError("spread_over needs by: cycles or seconds (a balanced draw takes every labelled window)")
        if self.held_back and self.held_back >= per_class:
            raise ValueError(f"held_back {self.held_back} must be below the {per_class} training cycles (pieces) per"
                             " class, so that some train")
        return self

    def per_class(self) -> int | None:
        """The intervals (cycles or stretches) drawn per class; None for a balanced draw."""
        if self.by == "balanced":
            return None
        return pieces_per_class(self.seconds, self.piece_seconds) if self.by == "seconds" else self.cycles

    def split(self, seed: int, held_back: int | None = None) -> FewShotSplit:
        """The seeded split this spec asks for (``held_back``: instead of the spec's own, e.g. fewer where K is
        smaller than it)."""
        held = self.held_back if held_back is None else held_back
        windows = None if self.windows == "all" else self.windows
        if self.by == "balanced":
            return FewShotSplit(by="balanced", seed=seed)
        if self.by == "seconds":
            return FewShotSplit(by="seconds", seconds=float(self.seconds), piece_seconds=self.piece_seconds,
                                per_class=self.per_class(), seed=seed, keep_overlap=self.keep_overlap,
                                train_windows=windows, held_back=held, spread_over=self.spread_over)
        return FewShotSplit(by="cycles", per_class=self.cycles, seed=seed, keep_overlap=self.keep_overlap,
                            contact=self.contact, train_windows=windows, held_back=held, spread_over=self.spread_over)


class FewShotSplit(_Spec):
    """The record of a few-shot split (:meth:`FewShotSpec.split`): K gait cycles (``by: cycles``) or S seconds in
    ``piece_seconds`` stretches (``by: seconds``) per class train, for classification tasks; in all, for tasks
    without classes; the rest tests. ``by: balanced``: as many labelled windows of every class as the rarest has
    train, nothing tests."""

    kind: Literal["few-shot"] = "few-shot"
    by: Literal["cycles", "seconds", "balanced"]
    seconds: float | None = None
    piece_seconds: float | None = None
    per_class: int | None = Field(default=None, ge=1)
    seed: int = 0
    keep_overlap: bool = False
    contact: ContactSettings | None = None
    train_windows: Literal["one_class"] | None = None  # None: every window ending in a training interval
    held_back: int = Field(default=0, ge=0)  # of the per_class intervals: held back (the split's val part)
    spread_over: str | None = None  # a task without classes: the recordings' label its intervals spread over

    @model_validator(mode="after")
    def _some_train(self):
        if self.by != "balanced" and self.per_class is None:
            raise ValueError(f"by: {self.by} needs per_class")
        if self.held_back and (self.per_class is None or self.held_back >= self.per_class):
            raise ValueError(f"held_back {self.held_back} of {self.per_class} intervals per class leaves none to train")
        return self

    def record(self) -> dict[str, Any]:
        """As :meth:`_Spec.record`; ``held_back`` only where some intervals were held back (0.1's records stay)."""
        return self.model_dump(mode="json", exclude_none=True, exclude={"held_back"} if not self.held_back else None)

    def make(self, windows, task: str | None = None) -> tuple[Split, int]:
        if task is None:
            raise ValueError("a few-shot split is drawn for one task")
        return fewshot_split(windows, task, self)

    def describe(self, classes: bool = True, seeds: str | None = None) -> str:
        """In words (``seeds``: the seeds named instead of the record's own, for a sweep over several)."""
        each = "per class" if classes else "in all"
        seed = f"(seeds {seeds})" if seeds is not None else f"(seed {self.seed})"
        if self.by == "balanced":
            return f"every labelled window, as many of each class as the rarest has {seed}"
        amount = (f"{self.per_class} gait cycles {each}" if self.by == "cycles"
                  else f"{self.seconds:g} s {each} in {self.piece_seconds:g}-s stretches")
        overlap = "kept (the paper's protocol)" if self.keep_overlap else "excluded"
        pure = "; only windows lying wholly in one class train" if self.train_windows == "one_class" else ""
        held = (f"; {self.held_back} of them {each} held back to choose the epochs, then all train"
                if self.held_back else "")
        spread = f", spread over {self.spread_over}" if self.spread_over else ""
        return f"{amount}{spread} {seed}; test windows overlapping a training interval {overlap}{pure}{held}"


class AllWindows(_Spec):
    """Every labelled window tests (evaluation on new data)."""

    kind: Literal["all"] = "all"

    def make(self, windows, task: str | None = None) -> tuple[Split, int]:
        none = np.zeros(0, dtype=np.int64)
        return Split("all", none, none, np.arange(windows.ends.size)), 0

    def describe(self) -> str:
        return "every window"


SplitSpec = Annotated[RandomSplit | GroupSplit | FewShotSplit | AllWindows, Field(discriminator="kind")]
_ADAPTER: TypeAdapter = TypeAdapter(SplitSpec)


def parse_split(record: dict[str, Any], source: str = "checkpoint") -> RandomSplit | GroupSplit | FewShotSplit | AllWindows:
    """A split spec from its plain JSON form; an unknown or malformed record is one line naming ``source``."""
    try:
        return _ADAPTER.validate_python(record)
    except ValidationError as exc:
        raise CheckpointError(format_validation_error(exc, f"{source}: split", None)) from None
