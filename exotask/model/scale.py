"""Heads that also read the window's scale: the per-channel minimum and maximum that min–max scaling removes.

Per-window min–max scaling (the paper's pipeline) hands the backbone the *shape* of each channel and throws its
offset and range away (a thigh's mean inclination, the amplitude of its angular rate), which differ between
stairs and level ground. A task with ``window_scale: true`` gets them back at its head only: the ``2 × C``
values are batch-normalised (their units and ranges differ by orders of magnitude), repeated along the attached
block's length and stacked onto its channels, so the task's own head, built for ``(channels + 2C, length)``,
sees both. The backbone and every other head are unchanged.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn


class WindowScaleHead(nn.Module):
    """``forward(features, scale)``: the task's head on the attached features with the normalised scale stacked on."""

    def __init__(self, build_head: Callable[[tuple[int, int]], nn.Module], in_shape: tuple[int, int], n_scale: int):
        super().__init__()
        self.norm = nn.BatchNorm1d(n_scale)
        self.head = build_head((in_shape[0] + n_scale, in_shape[1]))

    def forward(self, features: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
        if self.training and scale.shape[0] == 1:  # batch statistics of one window do not exist: use the running ones
            n = self.norm
            s = F.batch_norm(scale, n.running_mean, n.running_var, n.weight, n.bias, False, 0.0, n.eps)
        else:
            s = self.norm(scale)
        s = s.unsqueeze(-1).expand(-1, -1, features.shape[-1])
        return self.head(torch.cat([features, s], dim=1))
