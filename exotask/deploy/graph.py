"""The model as a robot runs it: raw IMU samples in, decoded outputs of every task out, one backbone pass.

At a fixed rate the window pipeline's resampling to ``length`` records and its moving average are one constant
matrix (:func:`exotask.data.pipeline.linear_map`), and min–max scaling is a few reductions, so the whole input
pipeline is part of the graph and gives training's numbers.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ..data.pipeline import MINMAX_EPS, PipelineSettings, linear_map
from ..model.module import MultiTaskModule


class DeployGraph(nn.Module):
    """``forward(imu)``: ``imu`` float32 ``(batch, n_samples, 6)``, the last raw samples oldest first, in the
    recordings' SI units and channel order. Returns, per task in ``tasks``, ``(decoded, raw)``, flattened in
    that order: ``[task1, task1_raw, task2, task2_raw, ...]``."""

    def __init__(self, module: MultiTaskModule, pipeline: PipelineSettings, n_samples: int, tasks: Sequence[str]):
        super().__init__()
        self.module = module.eval()
        self.tasks = list(tasks)
        self.attach = {t: module.attach[t] for t in self.tasks}
        # transposed, (n_samples, length): samples (batch, 6, n) @ it gives channels-first records directly, so the
        # reductions run along contiguous memory and no transpose follows (7 % of the graph's time, measured)
        self.register_buffer("window_map_t", torch.from_numpy(linear_map(n_samples, pipeline).T.copy()).float())
        self.n_samples = n_samples

    @staticmethod
    def minmax(w: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor, eps: float = MINMAX_EPS) -> torch.Tensor:
        """:func:`exotask.data.pipeline.minmax` in torch operations, given each record's minimum ``lo`` and
        maximum ``hi`` over the last axis: a constant channel (range ≤ eps · max(1, |min|)) gives zeros, never
        NaN."""
        rng = hi - lo
        flat = rng <= eps * torch.clamp(lo.abs(), min=1.0)
        scale = torch.where(flat, 0.0, 1.0 / rng)
        return (w - lo) * scale

    def windows(self, imu: torch.Tensor) -> torch.Tensor:
        """The backbone's input ``(batch, 6, length)`` for raw windows ``(batch, n_samples, 6)``."""
        return self.inputs(imu)[0]

    def inputs(self, imu: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The backbone's input and each window's scale ``(batch, 12)``: every channel's minimum, then every
        channel's maximum (:func:`exotask.data.pipeline.build_inputs`). The minima and maxima are computed once
        and serve both."""
        w = torch.matmul(imu.transpose(1, 2), self.window_map_t)  # (batch, 6, length)
        lo, hi = w.amin(dim=2, keepdim=True), w.amax(dim=2, keepdim=True)
        return self.minmax(w, lo, hi), torch.cat([lo, hi], dim=1).squeeze(2)

    def raw_outputs(self, x: torch.Tensor, scale: torch.Tensor) -> dict[str, torch.Tensor]:
        """Every task's raw head output for the backbone's input ``x`` and the windows' ``scale``: one backbone
        pass (its attach blocks only)."""
        feats = self.module.backbone(x, set(self.attach.values()))
        raws = {}
        for t in self.tasks:
            head, at = self.module.heads[t], feats[self.attach[t]]
            raws[t] = head(at, scale) if t in self.module.window_scale else head(at)
        return raws

    def forward(self, imu: torch.Tensor) -> tuple[torch.Tensor, ...]:
        raws = self.raw_outputs(*self.inputs(imu))
        out: list[torch.Tensor] = []
        for t in self.tasks:
            out += [self.module.tasks[t].export_decode(raws[t]), raws[t]]
        return tuple(out)


class EnsembleGraph(nn.Module):
    """Several models of the same tasks as one graph: the input pipeline once (the members share it), each
    member's backbone and heads, then per task the task's own :meth:`~exotask.contracts.task.Task.average` of
    the members' raw outputs, decoded as one model's are. Inputs and outputs are a :class:`DeployGraph`'s."""

    def __init__(self, members: Sequence[DeployGraph]):
        super().__init__()
        if len(members) < 2:
            raise ValueError("an ensemble needs at least two members")
        first = members[0]
        self.members = nn.ModuleList(members)
        self.tasks = list(first.tasks)
        self.n_samples = first.n_samples
        self.averagers = {t: first.module.tasks[t] for t in self.tasks}

    @property
    def window_map_t(self) -> torch.Tensor:
        """The shared input pipeline's matrix (the first member's)."""
        return self.members[0].window_map_t

    def forward(self, imu: torch.Tensor) -> tuple[torch.Tensor, ...]:
        x, scale = self.members[0].inputs(imu)
        raws = [member.raw_outputs(x, scale) for member in self.members]
        out: list[torch.Tensor] = []
        for t in self.tasks:
            raw = self.averagers[t].average(torch.stack([r[t] for r in raws]))
            out += [self.averagers[t].export_decode(raw), raw]
        return tuple(out)
