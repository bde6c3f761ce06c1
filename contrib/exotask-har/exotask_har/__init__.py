"""Human activity recognition (HAR) as an exotask task plugin: ``activity``.

Targets come from the recording's per-sample ``activity`` label (HuGaDB's reader fills it from the files'
``act`` column; the generic CSV format reads it from a ``label_activity`` column). Samples whose activity is
empty or not one of the classes (after merging) are masked. Written against ``exotask.api`` only
(docs/how-to/write-a-task-plugin.md of exotask): the head (an MLP at the attach block), cross-entropy, the metrics and the decoding
are those of ``exotask.api.ClassificationTask``; this plugin adds the labels, the class list and merging.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from exotask.api import ClassificationTask, Recording, TaskLabels, label_capability

__version__ = "0.1.0"

#: HuGaDB v1's twelve activities, as its reader names them
HUGADB_ACTIVITIES = ["walking", "running", "going_up", "going_down", "sitting", "sitting_down", "standing_up",
                     "standing", "bicycling", "up_by_elevator", "down_by_elevator", "sitting_in_car"]


class ActivityOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    classes: list[str] = Field(default_factory=lambda: list(HUGADB_ACTIVITIES), min_length=2,
                               description="activity names in class-index order (after merging); others are masked")
    merge: dict[str, list[str]] = Field(
        default_factory=dict, description="class → the recorded activity names it stands for, e.g."
        " {elevator: [up_by_elevator, down_by_elevator]}; a recorded name not merged keeps its own name")
    hidden: list[int] = Field(default=[100], description="hidden layer widths of the MLP head")
    dropout: float = Field(default=0.0, ge=0, lt=1)

    @model_validator(mode="after")
    def _consistent(self):
        if len(set(self.classes)) != len(self.classes) or any(not c for c in self.classes):
            raise ValueError(f"classes must be distinct non-empty names, got {self.classes}")
        unknown = sorted(set(self.merge) - set(self.classes))
        if unknown:
            raise ValueError(f"merge names {', '.join(unknown)}, which is not in classes {self.classes}")
        seen: dict[str, str] = {}
        for target, sources in self.merge.items():
            if not sources:
                raise ValueError(f"merge.{target} lists no recorded activity")
            for s in sources:
                if s in seen and seen[s] != target:
                    raise ValueError(f"recorded activity '{s}' is merged into both '{seen[s]}' and '{target}'")
                seen[s] = target
        return self

    def class_of(self) -> dict[str, int]:
        """Recorded activity name → class index."""
        index = {c: i for i, c in enumerate(self.classes)}
        out = {c: i for c, i in index.items() if c not in self.merge}
        for target, sources in self.merge.items():
            out.update({s: index[target] for s in sources})
        return out


class ActivityTask(ClassificationTask):
    name = "activity"
    description = "activity class (HuGaDB's 12 by default: walking, running, stairs, sitting, standing, ...)"
    requires = frozenset({label_capability("activity")})
    requires_hint = "give a label_activity column (generic CSV), or read HuGaDB (its act column)"
    attach = "block4"
    outputs = "activity class name"
    Options = ActivityOptions

    def labels(self, recording: Recording) -> TaskLabels:
        return self.labels_from_names(recording.labels["activity"], self.options.class_of())
