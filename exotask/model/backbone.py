"""The shared feature network: a stack of Conv1d → BatchNorm → ReLU (→ MaxPool) blocks.

The default spec is Table 1 of Kim et al. Every block is a named attach point (``block1`` … ``blockN``; and
``input``, the window itself, for heads that bypass the backbone such as the paper's Model 3) whose
output shape is known before any data flows, so heads are built from it; one forward pass runs the blocks once,
up to the deepest block anyone asked for.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn

from .specs import INPUT, TABLE1, BackboneSpec, BlockSpec  # noqa: F401  (the spec, kept free of torch)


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
        return self.spec.check_attach(attach, who)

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
