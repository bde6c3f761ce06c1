"""Reports: balanced accuracy over the classes present, and library code that leaves logging, warnings and matplotlib
alone."""

from __future__ import annotations

import logging
import warnings

import numpy as np
import pytest

from exotask.workflows.reports import class_summary
from exotask.workflows.trainer import quiet_lightning


def test_balanced_accuracy_per_group_is_over_the_classes_present():
    one_class = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 499]])  # every window stair descent, one mistaken
    s = class_summary(one_class, ["level_walking", "stair_ascent", "stair_descent"])
    assert s["accuracy"] == pytest.approx(0.998) and s["balanced_accuracy"] == pytest.approx(0.998)
    assert s == {"accuracy": pytest.approx(0.998), "balanced_accuracy": pytest.approx(0.998),
                 "recall/stair_descent": pytest.approx(0.998)}
    two = np.array([[8, 2, 0], [0, 0, 0], [5, 0, 5]])
    assert class_summary(two, ["a", "b", "c"])["balanced_accuracy"] == pytest.approx((0.8 + 0.5) / 2)


def test_library_code_leaves_global_state_alone(tmp_path):
    import matplotlib

    backend = matplotlib.get_backend()
    level = logging.getLogger("lightning.pytorch").level
    filters = list(warnings.filters)
    from exotask.workflows import plots

    with quiet_lightning():
        assert logging.getLogger("lightning.pytorch").level == logging.WARNING
    plots.loss_curves({"train/loss": {0: 1.0, 1: 0.5}}, tmp_path / "l.png", "t")
    assert (tmp_path / "l.png").read_bytes()[:4] == b"\x89PNG"
    assert matplotlib.get_backend() == backend and logging.getLogger("lightning.pytorch").level == level
    assert warnings.filters == filters
