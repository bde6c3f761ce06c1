"""Loss weighting as a plugin contract: the built-in strategies on known values, their state in the optimiser and
the checkpoint, a third-party strategy found through ``exotask.weightings``, and balanced sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import yaml

from exotask.api import LossWeighting, weighting_violations
from exotask.config import ExotaskConfig, WeightingSettings, load_config
from exotask.contracts.registry import discover_weightings
from exotask.data.loaders import balanced_weights
from exotask.errors import ConfigError, PluginError
from exotask.model.checkpoint import load_model
from exotask.model.weighting import build_weighting

from .conftest import tiny_config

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


def test_config_takes_a_name_or_a_mapping():
    assert ExotaskConfig.model_validate({"train": {"weighting": "dwa"}}).train.weighting.name == "dwa"
    w = ExotaskConfig.model_validate({"train": {"weighting": {"name": "fixed", "options": {"weights": {"terrain": 2}}}}})
    assert w.train.weighting.options == {"weights": {"terrain": 2}}
    assert ExotaskConfig().train.weighting.name == "sum"


def test_unknown_strategy_and_bad_options_are_one_line_errors():
    with pytest.raises(PluginError, match="unknown loss weighting 'dwaa'.*did you mean dwa"):
        _build("dwaa")
    with pytest.raises(ConfigError, match="test.yaml.*train.weighting.options.temperature"):
        _build("dwa", {"temperature": -1})
    with pytest.raises(ConfigError, match="names cadence, which this fit does not train"):
        _build("fixed", {"weights": {"cadence": 1.0}})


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


@pytest.mark.parametrize("strategy", ["uncertainty", "dwa"])
def test_a_fit_keeps_the_strategy_state_in_the_checkpoint(tmp_path, strategy):
    from exotask.workflows.fit import fit

    path = tiny_config(tmp_path, train={"epochs": 2, "batch_size": 64, "lr": 1e-2, "weighting": strategy},
                       tasks={"gait_phase": {}, "terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}})
    fit(load_config(path), TASKS, tmp_path / "run", say=lambda *_: None)
    loaded = load_model(tmp_path / "run" / "model.ckpt")
    w = loaded.module.weighting
    assert type(w).name == strategy and w.task_names == TASKS
    assert loaded.meta["weighting"]["name"] == strategy
    log = (tmp_path / "run" / "logs" / "metrics.csv").read_text()
    assert "train/terrain/weight" in log
    if strategy == "uncertainty":
        assert not torch.allclose(w.log_variance, torch.zeros(2))  # trained by the optimiser with the model
    else:
        assert int(w.epochs) == 2 and not torch.allclose(w.lam, torch.ones(2))  # its history came back too


def test_balanced_weights_draw_each_class_equally():
    codes = np.array([0] * 90 + [1] * 9 + [2] * 1 + [-1] * 20)
    w = balanced_weights(codes)
    per_class = {c: w[codes == c].sum() for c in (-1, 0, 1, 2)}
    assert all(v == pytest.approx(1.0) for v in per_class.values())
    drawn = codes[torch.multinomial(torch.from_numpy(w), 40000, replacement=True,
                                    generator=torch.Generator().manual_seed(0)).numpy()]
    share = np.array([(drawn == c).mean() for c in (-1, 0, 1, 2)])
    assert np.allclose(share, 0.25, atol=0.02)


def test_balance_by_a_label_column_of_the_data(tmp_path):
    """train.balance may name a label column (terrain) when no terrain task is fitted: each terrain is drawn as
    often; a name that is neither a task nor a column is one line naming both."""
    from exotask.data.pipeline import PipelineSettings
    from exotask.data.windowset import WindowSet
    from exotask.recordings.synth import SynthSettings, generate
    from exotask.workflows.fit import fit
    from exotask_plugins.gait_phase import GaitPhaseTask

    recs = generate(SynthSettings(subjects=1, cadences=[100], seconds=6, seed=0))
    ws = WindowSet(recs, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=4))
    idx = np.arange(len(ws))
    codes = ws.class_codes("terrain", idx)
    terrain = ws.label_at_ends("terrain", idx // ws.n_copies)
    assert sorted(set(codes.tolist())) == [0, 1, 2] and len(set(zip(codes, terrain))) == 3  # one code per terrain
    cfg = load_config(tiny_config(tmp_path, train={"epochs": 1, "batch_size": 64, "balance": "terrain"}))
    said = []
    fit(cfg, ["gait_phase"], tmp_path / "run", say=said.append)
    assert any("balanced over the classes of 'terrain'" in s for s in said)
    bad = load_config(tiny_config(tmp_path, train={"epochs": 1, "balance": "surface"}))
    with pytest.raises(ConfigError, match="'surface', which is neither a classification task of this fit .* nor a label"
                                          " column of the data \\(columns: terrain\\)"):
        fit(bad, ["gait_phase"], tmp_path / "run2", say=lambda m: None)
