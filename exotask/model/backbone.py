"""The shared feature network: a stack of Conv1d → BatchNorm → ReLU (→ MaxPool) blocks.

The default spec is Table 1 of Kim et al. Every block is a named attach point (``block1`` … ``blockN``; and
``input``, the window itself, for heads that bypass the backbone such as the paper's Model 3) whose
output shape is known before any data flows, so heads are built from it; one forward pass runs the blocks once,
up to the deepest block anyone asked for.
"""

from __future__ import annotations

import difflib
from typing import Iterable

import torch
from pydantic import BaseModel, ConfigDict, Field
from torch import nn

from ..errors import PluginError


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

    in_channels: int = Field(default=6, ge=1)
    in_length: int = Field(default=200, ge=1)
    blocks: list[BlockSpec] = Field(default_factory=lambda: list(TABLE1), min_length=1)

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


INPUT = "input"


def block_name(i: int) -> str:
    return f"block{i}"


class Backbone(nn.Module):
    """The feature network built from a :class:`BackboneSpec`."""

    def __init__(self, spec: BackboneSpec):
        super().__init__()
        self.spec = spec
        self.feature_shapes = {INPUT: (spec.in_channels, spec.in_length), **spec.shapes()}
        layers = []
        c_in = spec.in_channels
        for b in spec.blocks:
            mods: list[nn.Module] = [nn.Conv1d(c_in, b.channels, b.kernel), nn.BatchNorm1d(b.channels), nn.ReLU()]
            if b.pool > 1:
                mods.append(nn.MaxPool1d(b.pool))
            layers.append(nn.Sequential(*mods))
            c_in = b.channels
        self.blocks = nn.ModuleList(layers)
        self.names = [block_name(i) for i in range(1, len(layers) + 1)]

    def depends_on(self, attach: str) -> list[str]:
        """The blocks whose weights shape the output of ``attach``."""
        return [] if attach == INPUT else self.names[: self.names.index(attach) + 1]

    def check_attach(self, attach: str, who: str) -> tuple[int, int]:
        """Output shape of attach point ``attach``, or a :class:`PluginError` naming ``who`` and close matches."""
        if attach in self.feature_shapes:
            return self.feature_shapes[attach]
        close = difflib.get_close_matches(attach, self.names, n=2)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise PluginError(
            f"{who} attaches to '{attach}', but the backbone has {INPUT}, {self.names[0]}…{self.names[-1]}{hint}"
        )

    def forward(self, x: torch.Tensor, outputs: Iterable[str]) -> dict[str, torch.Tensor]:
        """Run blocks up to the deepest of ``outputs`` once; return those blocks' outputs by name."""
        wanted = set(outputs)
        feats: dict[str, torch.Tensor] = {INPUT: x} if INPUT in wanted else {}
        deepest = max((self.names.index(n) for n in wanted if n != INPUT), default=-1)
        for i in range(deepest + 1):
            x = self.blocks[i](x)
            if self.names[i] in wanted:
                feats[self.names[i]] = x
        return feats
