"""Terrain classification (TC): level walking, stair ascent, stair descent (configurable) from the thigh IMU.

Labels come from the recording's per-sample ``terrain`` column; samples of any other or unknown terrain are
masked (and counted in the run's report). The head reads block 2, as the paper's TC head does, and is trained
with cross-entropy on logits.
"""

from __future__ import annotations

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, field_validator
from torch import nn
from torchmetrics.classification import MulticlassAccuracy, MulticlassConfusionMatrix, MulticlassF1Score

from exotask.api import BalancedAccuracy, Recording, Task, TaskLabels, label_capability, mlp_head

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


class TerrainTask(Task):
    name = "terrain"
    description = "terrain class (level walking / stair ascent / stair descent by default) from per-sample labels"
    requires = frozenset({label_capability("terrain")})
    requires_hint = "give a label_terrain column (docs/data-format.md)"
    # block 4, not the paper's block 2: on HuGaDB, per-user calibration over six unseen people measured best with a
    # head on block 3-4 (docs/results-hugadb.md, "Terrain for a new user"); configs/paper_tc.yaml keeps block 2
    attach = "block4"
    outputs = "terrain class name"
    Options = TerrainOptions

    def labels(self, recording: Recording) -> TaskLabels:
        index = {c: i for i, c in enumerate(self.options.classes)}
        names, inverse = np.unique(recording.labels["terrain"], return_inverse=True)
        codes = np.array([index.get(str(n), -1) for n in names], dtype=np.int64)[inverse]
        valid = codes >= 0  # other or unknown ("") terrains: masked
        return TaskLabels(np.where(valid, codes, 0), valid)

    def build_head(self, in_shape: tuple[int, int]) -> nn.Module:
        return mlp_head(in_shape, self.options.hidden, len(self.options.classes), self.options.dropout)

    def loss(self, output: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return nn.functional.cross_entropy(output, target, reduction="none")

    def metrics(self):
        k = len(self.options.classes)
        return {
            "accuracy": MulticlassAccuracy(num_classes=k, average="micro"),
            "balanced_accuracy": BalancedAccuracy(num_classes=k),
            "macro_f1": MulticlassF1Score(num_classes=k, average="macro"),
            "confusion": MulticlassConfusionMatrix(num_classes=k),
        }

    def decode(self, output: torch.Tensor) -> np.ndarray:
        return np.array(self.options.classes)[output.detach().argmax(dim=-1).cpu().numpy()]

    def export_decode(self, output: torch.Tensor) -> torch.Tensor:
        """Logits → class probabilities (softmax), in ``class_names()`` order."""
        return torch.softmax(output, dim=-1)

    def decode_target(self, target: torch.Tensor) -> np.ndarray:
        return np.array(self.options.classes)[target.cpu().numpy()]

    def class_names(self):
        return list(self.options.classes)
