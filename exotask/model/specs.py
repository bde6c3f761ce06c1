"""The model layer's settings (pydantic, no torch): the backbone's blocks, input shape and every attach point's
output shape; the optimiser; the strategy that combines the tasks' losses.

Kept apart from :mod:`.backbone` so that configs validate, and data tools run, without importing torch.
"""

from __future__ import annotations

import difflib
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..errors import PluginError

#: the attach point of heads that read the window itself (the paper's Model 3)
INPUT = "input"


class BlockSpec(BaseModel):
    """One convolutional block (no padding, stride 1)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    channels: int = Field(ge=1, description="output channels")
    kernel: int = Field(ge=1, description="kernel length over time")
    pool: int = Field(default=1, ge=1, description="max-pool size after ReLU (1 = none)")


#: Table 1 of the paper: (channels, kernel, pool) for blocks 1–9.
TABLE1 = [
    BlockSpec(channels=10, kernel=5, pool=2),
    BlockSpec(channels=20, kernel=5, pool=2),
    BlockSpec(channels=20, kernel=3),
    BlockSpec(channels=30, kernel=3),
    BlockSpec(channels=30, kernel=3),
    BlockSpec(channels=40, kernel=3),
    BlockSpec(channels=40, kernel=3),
    BlockSpec(channels=50, kernel=3),
    BlockSpec(channels=50, kernel=3),
]


class BackboneSpec(BaseModel):
    """Input shape and blocks of the backbone."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    in_channels: int = Field(default=6, ge=1, description="input channels (the thigh IMU's acc and gyro)")
    in_length: int = Field(default=200, ge=1, description="samples of a window after the pipeline's resampling")
    blocks: list[BlockSpec] = Field(default_factory=lambda: list(TABLE1), min_length=1, description="the convolution blocks, block1 first (default: the paper's Table 1)")

    def shapes(self) -> dict[str, tuple[int, int]]:
        """Output (channels, length) of every block, by attach-point name; raises if a block would be empty."""
        out: dict[str, tuple[int, int]] = {}
        length = self.in_length
        for i, b in enumerate(self.blocks, start=1):
            length = (length - b.kernel + 1) // b.pool
            if length < 1:
                raise ValueError(f"block{i} would output length {length} (< 1); input length {self.in_length} is too short")
            out[f"block{i}"] = (b.channels, length)
        return out

    def check_attach(self, attach: str, who: str) -> tuple[int, int]:
        """Output shape of attach point ``attach``, or a :class:`PluginError` naming ``who`` and close matches
        (no model, no torch needed: checked before any data is read)."""
        shapes = {INPUT: (self.in_channels, self.in_length), **self.shapes()}
        if attach in shapes:
            return shapes[attach]
        names = list(self.shapes())
        close = difflib.get_close_matches(attach, names, n=2)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise PluginError(f"{who} attaches to '{attach}', but the backbone has {INPUT}, {names[0]}…{names[-1]}{hint}")


class OptimSettings(BaseModel):
    """How trainable weights are optimised (``train`` in a config; a transferred head's own values override them)."""

    model_config = ConfigDict(extra="forbid")

    optimizer: Literal["adam", "adamw", "sgd"] = Field(default="adam", description="the optimiser")
    lr: float = Field(default=1e-4, gt=0, description="learning rate")
    weight_decay: float = Field(default=0.0, ge=0, description="weight decay (L2; decoupled for adamw)")
    schedule: Literal["constant", "cosine"] = Field(
        default="constant", description="learning rate: constant (the paper), or cosine decay to 0 over the run")

    def optim(self) -> dict[str, Any]:
        """What :class:`exotask.model.module.MultiTaskModule` optimises with (``optim=``)."""
        return {"optimizer": self.optimizer, "lr": self.lr, "weight_decay": self.weight_decay,
                "schedule": self.schedule}


class WeightingSettings(BaseModel):
    """How the tasks' losses of a joint fit are combined: a strategy of the entry-point group
    ``exotask.weightings`` (``exotask tasks`` lists them) and its options. ``train.weighting: dwa`` is short for
    ``{name: dwa}``."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(description="a strategy of exotask.weightings (exotask tasks lists them)")
    options: dict[str, Any] = Field(default_factory=dict, description="the strategy's own options")

    @model_validator(mode="before")
    @classmethod
    def _from_name(cls, value: Any) -> Any:
        return {"name": value} if isinstance(value, str) else value
