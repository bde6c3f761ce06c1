"""A classification task's offset calibration: per-class logit shifts fit to the calibration windows, folded into
the output layer's bias and nothing else."""

from __future__ import annotations

import pytest
import torch
from exotask_plugins.terrain import TerrainTask

from exotask.errors import DataError
from exotask.model.classification import logit_shifts


def windows(n: int = 3000, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Logits of a fair classifier of three classes (the true class +2, noise) and their targets."""
    g = torch.Generator().manual_seed(seed)
    y = torch.randint(0, 3, (n,), generator=g)
    return torch.nn.functional.one_hot(y, 3).float() * 2 + torch.randn(n, 3, generator=g), y


def test_logit_shifts_find_a_constant_offset_of_the_logits():
    z, y = windows()
    offset = torch.tensor([1.0, -0.5, -0.5])
    torch.testing.assert_close(logit_shifts(z - offset, y, 3), offset, atol=0.05, rtol=0)
    assert logit_shifts(z, y, 3).abs().max() < 0.05  # a fair classifier is left alone
    # a shift common to every class is no shift: the same answer
    torch.testing.assert_close(logit_shifts(z + 3.0, y, 3), logit_shifts(z, y, 3), atol=1e-4, rtol=0)


def test_remove_offset_moves_only_the_output_bias_and_needs_every_class():
    task = TerrainTask({"classes": ["level_walking", "stair_ascent", "stair_descent"]})
    torch.manual_seed(0)
    head = task.build_head((8, 4))
    x = torch.randn(600, 8, 4)
    with torch.no_grad():
        y = head(x).argmax(dim=1)  # the head is right on these windows
        biased = head(x) + torch.tensor([0.0, 2.0, -2.0])  # but a new wearer's windows lean towards one class
    head[-1].bias.data += torch.tensor([0.0, 2.0, -2.0])
    weights = {k: v.clone() for k, v in head.state_dict().items()}
    removed = task.remove_offset(head, biased, y)
    assert set(removed) == {"logit_shift/level_walking", "logit_shift/stair_ascent", "logit_shift/stair_descent"}
    assert removed["logit_shift/stair_ascent"] < removed["logit_shift/level_walking"] < removed["logit_shift/stair_descent"]
    changed = [k for k, v in head.state_dict().items() if not torch.equal(v, weights[k])]
    assert changed == [f"{len(head) - 1}.bias"]
    with torch.no_grad():
        assert (head(x).argmax(dim=1) == y).float().mean() > (biased.argmax(dim=1) == y).float().mean()
    with pytest.raises(DataError, match="no calibration window of stair_descent"):
        task.remove_offset(head, biased[y != 2], y[y != 2])
