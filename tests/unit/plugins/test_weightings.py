"""The built-in loss weightings (sum, fixed, uncertainty, dwa) on known values, found through exotask.weightings."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from exotask.config import WeightingSettings
from exotask.contracts.registry import discover_weightings
from exotask.model.weighting import build_weighting

TASKS = ["gait_phase", "terrain"]


def _build(name, options=None, tasks=TASKS):
    weighting, record = build_weighting(WeightingSettings(name=name, options=options or {}), tasks, "test.yaml")
    return weighting, record


def test_builtins_are_found_through_the_entry_point_group():
    reg = discover_weightings()
    assert {"sum", "fixed", "uncertainty", "dwa"} <= set(reg.names())
    assert all(reg.get(n).distribution == "exotask" for n in ("sum", "fixed", "uncertainty", "dwa"))
    _, record = _build("dwa")
    assert record["class"] == "exotask_plugins.weightings:DynamicWeightAverage" and record["tasks"] == TASKS


def test_sum_and_fixed_on_known_values():
    losses = {"gait_phase": torch.tensor(0.5), "terrain": torch.tensor(2.0)}
    assert _build("sum")[0](losses).item() == pytest.approx(2.5)
    assert _build("fixed", {"weights": {"terrain": 0.25}})[0](losses).item() == pytest.approx(0.5 + 0.5)


def test_uncertainty_formula_gradient_and_optimiser():
    w, _ = _build("uncertainty")
    with torch.no_grad():
        w.log_variance.copy_(torch.tensor([0.0, math.log(4.0)]))
    losses = {"gait_phase": torch.tensor(0.5), "terrain": torch.tensor(2.0)}
    value = w(losses)
    assert value.item() == pytest.approx(0.5 * 0.5 + 0.0 + 0.5 * 2.0 / 4.0 + 0.5 * math.log(4.0))
    value.backward()
    # d/ds (½e^{-s}L + ½s) = ½(1 − e^{-s}L): 0.25 for L = 0.5, s = 0; 0.25 for L = 2, s = log 4
    assert w.log_variance.grad.tolist() == pytest.approx([0.25, 0.25])
    assert w.weights() == pytest.approx({"gait_phase": 0.5, "terrain": 0.125})
    # a task absent from a batch adds nothing, not even its ½s
    assert w({"terrain": torch.tensor(2.0)}).item() == pytest.approx(0.5 * 2.0 / 4.0 + 0.5 * math.log(4.0))


def test_dwa_weights_follow_the_loss_ratios_of_the_last_two_epochs():
    w, _ = _build("dwa", {"temperature": 2.0})
    w.train()
    epochs = [(1.0, 1.0), (0.5, 0.9), (0.25, 0.9)]  # mean training loss per epoch (gait_phase, terrain)
    seen = []
    for gp, tc in epochs:
        seen.append(w.weights())
        for scale in (0.5, 1.5):  # two batches per epoch, their mean is the epoch's value
            w({"gait_phase": torch.tensor(gp * scale), "terrain": torch.tensor(tc * scale)})
        w.on_train_epoch_end()
    assert seen[0] == seen[1] == pytest.approx({"gait_phase": 1.0, "terrain": 1.0})  # the first two epochs
    r = np.array([0.5 / 1.0, 0.9 / 1.0])
    expect = 2 * np.exp(r / 2) / np.exp(r / 2).sum()
    assert seen[2] == pytest.approx(dict(zip(TASKS, expect)))
    assert seen[2]["terrain"] > seen[2]["gait_phase"]  # the task whose loss stalled gains weight
    # evaluation batches do not count towards the epoch statistics
    w.eval()
    w({"gait_phase": torch.tensor(100.0), "terrain": torch.tensor(100.0)})
    assert not any(m.update_called for m in w.epoch_loss)
