"""Terrain classification (TC): level walking, stair ascent, stair descent (configurable) from the thigh IMU.

Labels come from the recording's per-sample ``terrain`` column; samples of any other or unknown terrain are
masked (and counted in the run's report). The head reads block 4 by default (the paper's TC head reads block 2:
``tasks.terrain.attach``); head, cross-entropy, metrics and decoding are ``exotask.api.ClassificationTask``'s.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, field_validator

from exotask.api import ClassificationTask, Recording, TaskLabels, label_capability

DEFAULT_CLASSES = ["level_walking", "stair_ascent", "stair_descent"]


class TerrainOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    classes: list[str] = Field(default_factory=lambda: list(DEFAULT_CLASSES), min_length=2,
                               description="terrain names, in class-index order; other terrains are masked")
    hidden: list[int] = Field(default=[100], description="hidden layer widths of the MLP head")
    dropout: float = Field(default=0.0, ge=0, lt=1)

    @field_validator("classes")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v) or any(not c for c in v):
            raise ValueError(f"classes must be distinct non-empty names, got {v}")
        return v


class TerrainTask(ClassificationTask):
    name = "terrain"
    description = "terrain class (level walking / stair ascent / stair descent by default) from per-sample labels"
    requires = frozenset({label_capability("terrain")})
    requires_hint = "give a label_terrain column (docs/reference/data-format.md)"
    # block 4, not the paper's block 2: on HuGaDB, per-user calibration over six unseen people measured best with a
    # head on block 3-4 (docs/results/hugadb.md, "Terrain for a new user"); configs/paper_tc.yaml keeps block 2
    attach = "block4"
    outputs = "terrain class name"
    Options = TerrainOptions

    def labels(self, recording: Recording) -> TaskLabels:
        return self.labels_from_names(recording.labels["terrain"])  # other or unknown ("") terrains: masked
