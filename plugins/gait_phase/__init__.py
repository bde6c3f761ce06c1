"""Gait phase recognition (GPR): continuous phase of the gait cycle, 0–100 %, from the thigh IMU.

Labels follow Kim et al.: 0 % at the foot lifting point (FLP), 40 % at the foot stepping point (FSP), linear
in time between; the target is the unit vector (cos θ, sin θ) with θ = 2π·phase/100, decoded with atan2.
The paper's head ends in a ReLU, which cannot produce the negative half of cos/sin: this head's output layer
is linear instead. Offset calibration (``exotask calibrate --method offset``) turns that output by the head's lead
on the calibration cycles: another lab's definition of the events is mostly such a lead.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field
from torch import nn

from exotask.api import (
    CONTACT,
    CircularRMSE,
    ContactSettings,
    Recording,
    Task,
    TaskLabels,
    mlp_head,
    output_layer,
    phase_labels,
    recording_cycles,
)


def phase_to_vector(phase: np.ndarray | torch.Tensor):
    """Gait phase in % → (cos θ, sin θ), stacked on the last axis."""
    lib = torch if isinstance(phase, torch.Tensor) else np
    theta = 2 * math.pi * phase / 100.0
    return lib.stack([lib.cos(theta), lib.sin(theta)], -1)


def vector_to_phase(vec: np.ndarray | torch.Tensor):
    """(x, y) on the last axis → gait phase in % in [0, 100): ((atan2(y, x) + 2π) mod 2π) · 100 / 2π."""
    lib = torch if isinstance(vec, torch.Tensor) else np
    theta = lib.arctan2(vec[..., 1], vec[..., 0])
    return lib.remainder(theta + 2 * math.pi, 2 * math.pi) * (100.0 / (2 * math.pi))


class PhaseRMSE(CircularRMSE):
    """Circular RMSE in % of the gait cycle, fed with (cos, sin) outputs and targets."""

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> None:  # type: ignore[override]
        super().update(vector_to_phase(pred), vector_to_phase(target))


class GaitPhaseOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    fsp_percent: float = Field(default=40.0, gt=0, lt=100, description="phase assigned to the foot stepping point")
    contact: ContactSettings = Field(default_factory=ContactSettings)
    hidden: list[int] = Field(default=[100], description="hidden layer widths of the MLP head")
    dropout: float = Field(default=0.0, ge=0, lt=1)


class GaitPhaseTask(Task):
    name = "gait_phase"
    description = "continuous gait phase (0-100 %) from foot-contact events, regressed as (cos, sin)"
    requires = frozenset({CONTACT})
    requires_hint = ("give fsr_heel and fsr_toe columns, a 0/1 contact column or the foot-IMU columns foot_acc_x …"
                     " foot_gyro_z (docs/reference/data-format.md)")
    attach = "block9"
    outputs = "gait phase in % [0, 100)"
    Options = GaitPhaseOptions

    def labels(self, recording: Recording) -> TaskLabels:
        cycles = recording_cycles(recording, self.options.contact)
        phase, valid = phase_labels(recording.n_samples, cycles, self.options.fsp_percent)
        return TaskLabels(phase_to_vector(phase).astype(np.float32), valid)

    def build_head(self, in_shape: tuple[int, int]) -> nn.Module:
        return mlp_head(in_shape, self.options.hidden, 2, self.options.dropout)

    def loss(self, output: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return ((output - target) ** 2).mean(dim=1)

    def metrics(self):
        return {"rmse": PhaseRMSE()}

    def decode(self, output: torch.Tensor) -> np.ndarray:
        return self.export_decode(output.detach().cpu()).numpy()

    def export_decode(self, output: torch.Tensor) -> torch.Tensor:
        """(cos, sin) → phase in % [0, 100), with atan2: the same function in training, predict and the graph."""
        return vector_to_phase(output)

    def average(self, outputs: torch.Tensor) -> torch.Tensor:
        """Members' (cos, sin) → the mean of their unit vectors: its angle is the circular mean of the members'
        phases (each member counts alike, however long its vector)."""
        return (outputs / outputs.norm(dim=-1, keepdim=True).clamp_min(1e-12)).mean(dim=0)

    def remove_offset(self, head: nn.Module, output: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
        """Turn the head's (cos, sin) output by minus its lead on the calibration windows: the circular mean of
        prediction − label (% of the cycle), folded into the output layer (``R W``, ``R b``), so every decoded
        phase moves by it and nothing else changes (one number; another lab's event definition is mostly one)."""
        d = torch.atan2(output[:, 1], output[:, 0]) - torch.atan2(target[:, 1], target[:, 0])
        lead = torch.atan2(torch.sin(d).double().mean(), torch.cos(d).double().mean()).item()
        last = output_layer(head)
        c, s = math.cos(-lead), math.sin(-lead)
        turn = torch.tensor([[c, -s], [s, c]], dtype=last.weight.dtype, device=last.weight.device)
        with torch.no_grad():
            last.weight.copy_(turn @ last.weight)
            if last.bias is not None:
                last.bias.copy_(turn @ last.bias)
        return {"lead_pct": lead * 100 / (2 * math.pi)}
