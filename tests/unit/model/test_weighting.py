"""Loss weighting as a plugin contract: built by name from config, its errors, contract violations, a third party's
strategy."""

from __future__ import annotations

import pytest
import torch

from exotask.api import LossWeighting, weighting_violations
from exotask.config import ExotaskConfig, WeightingSettings
from exotask.contracts.registry import discover_weightings
from exotask.errors import ConfigError, PluginError
from exotask.model.weighting import build_weighting

TASKS = ["gait_phase", "terrain"]


def _build(name, options=None, tasks=TASKS):
    weighting, record = build_weighting(WeightingSettings(name=name, options=options or {}), tasks, "test.yaml")
    return weighting, record


def test_config_takes_a_name_or_a_mapping():
    assert ExotaskConfig.model_validate({"train": {"weighting": "dwa"}}).train.weighting.name == "dwa"
    w = ExotaskConfig.model_validate({"train": {"weighting": {"name": "fixed", "options": {"weights": {"terrain": 2}}}}})
    assert w.train.weighting.options == {"weights": {"terrain": 2}}
    assert ExotaskConfig().train.weighting is None  # no strategy: the module sums the losses itself
    assert _build("sum")[0] is not None and build_weighting(None, TASKS, "test.yaml") == (None, None)


def test_unknown_strategy_and_bad_options_are_one_line_errors():
    with pytest.raises(PluginError, match="unknown loss weighting 'dwaa'.*did you mean dwa"):
        _build("dwaa")
    with pytest.raises(ConfigError, match="test.yaml.*train.weighting.options.temperature"):
        _build("dwa", {"temperature": -1})
    with pytest.raises(ConfigError, match="names cadence, which this fit does not train"):
        _build("fixed", {"weights": {"cadence": 1.0}})


def test_contract_violations():
    class NoForward(LossWeighting):
        name = "x"
        description = "d"

    assert "does not implement forward" in "; ".join(weighting_violations(NoForward, "x"))
    assert "differs from its entry-point name" in "; ".join(weighting_violations(NoForward, "y"))
    assert "subclass of exotask.api.LossWeighting" in weighting_violations(object, "x")[0]


def test_third_party_strategy_from_package_metadata(plugin_path):
    plugin_path("weighting")
    reg = discover_weightings()
    entry = reg.get("gls")
    assert (entry.distribution, entry.version) == ("exotask-gls", "0.1.0")
    w, _ = _build("gls")
    assert w({"gait_phase": torch.tensor(0.5), "terrain": torch.tensor(2.0)}).item() == pytest.approx(1.0)
