"""Transfer of a new head onto a trained model: old outputs untouched, partial freezing, its errors, regression tasks,
window-scale heads, held-back cycles, turned windows and made class changes, calibration of an existing head, and
heads trained on stored frozen features."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from exotask_plugins.terrain import TerrainTask

from exotask.config import HeadRecipe, load_config, merge_settings, parse_config
from exotask.contracts.registry import discover_tasks
from exotask.data.fewshot import fewshot_split, one_class_windows
from exotask.data.pipeline import PipelineSettings, build_inputs
from exotask.data.specs import FewShotSpec
from exotask.data.windowset import WindowSet
from exotask.errors import CheckpointError, ConfigError, DataError, PluginError
from exotask.model.checkpoint import load_model
from exotask.model.scale import WindowScaleHead
from exotask.model.specs import OptimSettings
from exotask.recordings.recording import Recording
from exotask.workflows.evaluate import evaluate
from exotask.workflows.frozen import FeatureFit, frozen_for, train_head_on_features
from exotask.workflows.reports import class_summary
from exotask.workflows.tasks import resolve_task
from exotask.workflows.transfer import HeadModel, HeadRun, HeadWindows, score_head, train_head, transfer
from tests.helpers import small_config


def test_transfer_keeps_old_head_bit_identical_and_trains_the_new_one(gpr, tmp_path, recordings):
    before = load_model(gpr).module
    out = tmp_path / "tc"
    result = transfer(gpr, "terrain", small_config(), out)
    after = load_model(out / "model.ckpt")
    assert set(after.module.tasks) == {"gait_phase", "terrain"}
    assert after.meta["tasks"]["terrain"]["attach"] == "block4"  # the plugin's default
    sd0, sd1 = before.state_dict(), after.module.state_dict()
    for key, value in sd0.items():
        if not key.startswith(("val_metrics", "test_metrics")):
            assert torch.equal(value, sd1[key]), key  # backbone, BN statistics and the old head untouched
    ws = WindowSet(recordings, {"gait_phase": before.tasks["gait_phase"]}, PipelineSettings())
    x = ws.batch(np.arange(64))["x"]
    with torch.no_grad():
        assert torch.equal(before(x)["gait_phase"], after.module(x)["gait_phase"])
    assert result.metrics["test"]["terrain/accuracy"] > 0.5
    assert result.metrics["protocol"]["per_class"] == 3 and result.metrics["excluded_overlapping_windows"] > 0
    # one checkpoint serves both tasks, each on its own test split
    ev = evaluate(out / "model.ckpt")
    assert ev["test"]["terrain/accuracy"] == pytest.approx(result.metrics["test"]["terrain/accuracy"])
    gp = json.loads((gpr.parent / "metrics.json").read_text())["test"]["gait_phase/rmse"]
    assert ev["test"]["gait_phase/rmse"] == pytest.approx(gp, rel=1e-9)


def test_partial_freeze_trains_the_unfrozen_blocks(gpr, tmp_path, messages):
    transfer(gpr, "terrain", small_config(transfer={"head": {"freeze": "1"}}), tmp_path / "p")
    assert any("block2" in m and "outputs of task 'gait_phase' will change" in m for m in messages)
    a, b = load_model(gpr).module.state_dict(), load_model(tmp_path / "p" / "model.ckpt").module.state_dict()
    assert torch.equal(a["backbone.blocks.0.0.weight"], b["backbone.blocks.0.0.weight"])
    assert not torch.equal(a["backbone.blocks.1.0.weight"], b["backbone.blocks.1.0.weight"])
    # the unfrozen block trains in train mode: its BatchNorm statistics follow the new data; frozen ones do not
    assert not torch.equal(a["backbone.blocks.1.1.running_mean"], b["backbone.blocks.1.1.running_mean"])
    assert torch.equal(a["backbone.blocks.0.1.running_mean"], b["backbone.blocks.0.1.running_mean"])


def test_transfer_errors(gpr, tmp_path, recordings):
    out = tmp_path / "once"
    transfer(gpr, "terrain", small_config(), out)
    with pytest.raises(CheckpointError, match="already has task 'terrain'; pass --replace"):
        transfer(out / "model.ckpt", "terrain", small_config(), tmp_path / "twice")
    transfer(out / "model.ckpt", "terrain", small_config(), tmp_path / "replaced", replace=True)
    with pytest.raises(PluginError, match="attaches to 'block12'"):
        transfer(gpr, "terrain", small_config(tasks={"terrain": {"attach": "block12"}}), tmp_path / "e1")
    with pytest.raises(DataError, match="only .* gait cycles of class 'level_walking'.*1000 per class"):
        transfer(gpr, "terrain", small_config(transfer={"shots": {"cycles": 1000}}), tmp_path / "e2")
    ckpt = torch.load(gpr, weights_only=True)
    ckpt["exotask"]["format_version"] = 99
    torch.save(ckpt, tmp_path / "future.ckpt")
    with pytest.raises(CheckpointError, match="format version 99 is newer"):
        transfer(tmp_path / "future.ckpt", "terrain", small_config(), tmp_path / "e3")
    ckpt["exotask"] = {"format": "something-else"}
    torch.save(ckpt, tmp_path / "alien.ckpt")
    with pytest.raises(CheckpointError, match="not an exotask checkpoint"):
        transfer(tmp_path / "alien.ckpt", "terrain", small_config(), tmp_path / "e4")
    from exotask.recordings.csvformat import write_folder

    unlabelled = [Recording(rate=r.rate, imu=r.imu, fsr=r.fsr, subject=r.subject, recording_id=r.recording_id)
                  for r in recordings]
    write_folder(unlabelled, tmp_path / "nolabels")
    with pytest.raises(DataError, match="task 'terrain' has no labelled samples.*label:terrain"):
        transfer(gpr, "terrain", small_config(data={"path": str(tmp_path / "nolabels")}), tmp_path / "e5")
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith((".e", "e"))) == []


def test_transfer_of_a_regression_task_draws_cycles_or_seconds_in_all(tmp_path, gpr, plugin_path):
    plugin_path("cadence")
    cfg = parse_config({"transfer": {"head": {"epochs": 1}, "shots": {"cycles": 4}}, "train": {"lr": 1e-3}})
    res = transfer(gpr, "cadence", cfg, tmp_path / "cad")
    assert res.metrics["protocol"]["per_class"] == 4 and "in all" in res.metrics["protocol"]["description"]
    assert res.metrics["test"]["cadence/mae"] > 0
    cfg = parse_config({"transfer": {"head": {"epochs": 1}, "shots": {"seconds": 3}}})
    res = transfer(gpr, "cadence", cfg, tmp_path / "cad2")
    assert res.metrics["protocol"]["by"] == "seconds" and res.metrics["windows"]["train"] > 0
    assert set(load_model(tmp_path / "cad2" / "model.ckpt").module.tasks) == {"gait_phase", "cadence"}
    assert set(load_config(tmp_path / "cad2" / "config.yaml").tasks) == {"gait_phase", "cadence"}
    with pytest.raises(DataError, match="balanced draws as many windows of every class, and task 'cadence' has no"):
        transfer(gpr, "cadence", parse_config({"transfer": {"shots": {"by": "balanced"}}}), tmp_path / "cad3")
    assert not (tmp_path / "cad3").exists()


def config(**over):
    """:func:`small_config` whose new heads train for 2 epochs."""
    return small_config(**merge_settings({"transfer": {"head": {"epochs": 2}}}, over))


@pytest.fixture(scope="module")
def windows(recordings):
    return WindowSet(recordings, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def test_a_window_scale_head_trains_saves_loads_and_exports(gpr, tmp_path, recordings):
    cfg = config(tasks={"terrain": {"window_scale": True}})
    res = transfer(gpr, "terrain", cfg, tmp_path / "tc")
    loaded = load_model(res.out / "model.ckpt")
    assert loaded.meta["tasks"]["terrain"]["window_scale"] is True
    assert "window_scale: true" in (res.out / "config.yaml").read_text()
    module = loaded.module
    assert isinstance(module.heads["terrain"], WindowScaleHead) and module.window_scale == {"terrain"}
    assert not isinstance(module.heads["gait_phase"], WindowScaleHead)
    rec = recordings[0]
    ends = np.arange(100, 400, 7)
    x, scale = build_inputs(rec.imu, ends, np.full(ends.size, 80), loaded.pipeline)
    x, scale = torch.from_numpy(x), torch.from_numpy(scale)
    with torch.no_grad():
        out = module(x, None, scale)
        other = module(x, None, scale * 2.0)
        with pytest.raises(ValueError, match="window scale"):
            module(x)
    assert not torch.allclose(out["terrain"], other["terrain"])  # the head reads the scale
    head = module.heads["terrain"].train()  # a last training batch of one window (batch statistics undefined)
    at = module.attach["terrain"]
    assert head(module.backbone(x[:1], {at})[at], scale[:1]).shape == (1, 3)
    module.eval()
    torch.testing.assert_close(out["gait_phase"], other["gait_phase"])  # the others do not
    pytest.importorskip("onnxruntime")
    from exotask.deploy.export import export_model
    from exotask.stream import StreamPredictor

    export_model(res.out / "model.ckpt", tmp_path / "m.onnx")
    raw = np.stack([rec.imu[e - 79 : e + 1] for e in ends]).astype(np.float32)
    _, terrain = StreamPredictor(tmp_path / "m.onnx").predict_windows(raw)
    np.testing.assert_allclose(terrain, torch.softmax(out["terrain"], -1).numpy(), atol=1e-4)


def test_transfer_with_held_back_cycles_trains_all_of_them_for_the_chosen_epochs(gpr, tmp_path, messages):
    cfg = config(tasks={"terrain": {"attach": "block4"}}, transfer={"head": {"epochs": 4}, "shots": {"held_back": 1}})
    run = transfer(gpr, "terrain", cfg, tmp_path / "held")
    history = load_model(run.out / "model.ckpt").meta["history"][-1]
    losses = history["held_back"]["loss_per_epoch"]
    assert len(losses) == 4 and history["epochs"] == int(np.argmin(losses)) + 1
    assert any(f"lowest loss after epoch {history['epochs']} of 4" in m for m in messages)
    assert sum(m.startswith("epoch ") for m in messages) == history["epochs"]  # the trial's epochs are not shown
    # the head's recipe is stored beside it: how it trained, at which block, for how many epochs
    recipe = load_model(run.out / "model.ckpt").meta["tasks"]["terrain"]["recipe"]
    assert {k: recipe[k] for k in ("epochs", "lr", "stride", "schedule", "freeze", "bn_fixed", "transitions")} == {
        "epochs": 4, "lr": None, "stride": None, "schedule": None, "freeze": "all", "bn_fixed": True, "transitions": 0}
    assert recipe["attach"] == "block4" and recipe["epochs_trained"] == history["epochs"] and not recipe["calibrated"]
    assert recipe["optim"]["lr"] == cfg.train.lr and len(recipe["frozen"]) == 9
    # every one of the 3 cycles per terrain trains the final head: as many training windows as without holding back
    plain = transfer(gpr, "terrain", config(tasks={"terrain": {"attach": "block4"}}), tmp_path / "plain")
    assert run.metrics["windows"] == plain.metrics["windows"]


def test_the_epoch_count_is_that_of_the_lowest_held_back_loss():
    from exotask.workflows.transfer import held_back_losses, lowest_epoch

    class Fake:
        def __init__(self, losses):
            self.losses = losses

        def __call__(self, curve):
            for loss in self.losses:  # what Lightning hands the callback after each epoch's validation
                curve.on_train_epoch_end(SimpleNamespace(callback_metrics={"val/terrain/loss": torch.tensor(loss)}), None)

    losses = held_back_losses(Fake([0.9, 0.5, 0.4, 0.45, 0.4]), "terrain")
    assert losses == pytest.approx([0.9, 0.5, 0.4, 0.45, 0.4]) and lowest_epoch(losses) == 3  # the first on ties
    assert lowest_epoch([0.3, 0.5]) == 1
    # a head that came trained competes as epoch 0: kept when no epoch beats it (ties too), trained when one does
    assert lowest_epoch([0.9, 0.5], start=0.5) == 0
    assert lowest_epoch([0.9, 0.4], start=0.5) == 2
    with pytest.raises(ValueError, match="no validation loss"):
        held_back_losses(lambda curve: None, "terrain")


def _model1(gpr, seed=0) -> HeadModel:
    """Model 1 on the session's backbone: a new terrain head at block 4 on its frozen blocks (BatchNorm fixed)."""
    module = load_model(gpr).module.train()
    head = resolve_task(config(tasks={"terrain": {"attach": "block4"}}), "terrain", discover_tasks())
    torch.manual_seed(seed)
    return HeadModel.new(module, head, list(module.backbone.names), True)


RUN = HeadRun(32, 0, OptimSettings(lr=1e-3))


def test_a_head_trained_on_stored_frozen_features_equals_the_full_training(gpr, windows):
    split, _ = fewshot_split(windows, "terrain", FewShotSpec(cycles=2).split(0))
    data = HeadWindows(windows, split.train)
    full, stored = _model1(gpr), _model1(gpr)
    assert stored.reads_fixed_features() and frozen_for(stored.module, "terrain")
    train_head(full, data, HeadRecipe(epochs=3), RUN)
    train_head(stored, data, HeadRecipe(epochs=3), replace(RUN, cache_features=True))
    for (name, a), b in zip(full.module.heads["terrain"].state_dict().items(),
                            stored.module.heads["terrain"].state_dict().values()):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4, msg=name)
    unfrozen = copy.deepcopy(stored)
    unfrozen.module.backbone.blocks[0].requires_grad_(True)
    assert not frozen_for(unfrozen.module, "terrain") and not unfrozen.reads_fixed_features()
    with pytest.raises(ValueError, match="not all frozen"):
        train_head_on_features(unfrozen.module, "terrain", windows, windows.windows_of(split.train), FeatureFit(1, 32, 0))
    adapting = _model1(gpr)
    adapting.keep_eval.clear()  # BatchNorm statistics that follow the new data: the features change while it trains
    assert frozen_for(adapting.module, "terrain") and not adapting.reads_fixed_features()


def test_one_scoring_pass_gives_the_test_metrics_and_per_group_recall(gpr, windows):
    split, _ = fewshot_split(windows, "terrain", FewShotSpec(cycles=2).split(0))
    test_idx = windows.windows_of(split.test)
    groups = np.where(one_class_windows(windows, "terrain", test_idx // windows.n_copies), "one", "change")
    data = HeadWindows(windows, split.train, test=test_idx, groups={"span": groups})
    model = _model1(gpr)
    result = train_head(model, data, HeadRecipe(epochs=1), replace(RUN, batch_size=64))
    conf = np.array(result.matrices["terrain/confusion"])
    names = TerrainTask().class_names()
    summary = class_summary(conf, names)
    assert conf.sum() == test_idx.size and set(result.by_group) == {"span"}
    for key in ("accuracy", "balanced_accuracy"):
        assert result.test[f"terrain/{key}"] == pytest.approx(summary[key], abs=1e-6)
    module = model.module.eval()
    losses, predicted, true = [], [], []
    with torch.no_grad():  # the head's outputs on the test windows, computed here
        for b in (windows.batch(test_idx[i:i + 256]) for i in range(0, test_idx.size, 256)):
            out, target = module(b["x"], ["terrain"], b["scale"])["terrain"], b["target"]["terrain"]
            losses.append(module.tasks["terrain"].loss(out, target))
            predicted.append(out.argmax(-1))
            true.append(target)
    predicted, true = torch.cat(predicted).numpy(), torch.cat(true).numpy()
    assert result.test["terrain/loss"] == pytest.approx(float(torch.cat(losses).mean()), rel=1e-4)
    own = np.zeros_like(conf)
    np.add.at(own, (true, predicted), 1)
    assert (own == conf).all()  # the confusion matrix is of these outputs
    tp, fp, fn = np.diag(conf), conf.sum(0) - np.diag(conf), conf.sum(1) - np.diag(conf)
    seen = tp + fp + fn > 0
    assert result.test["terrain/macro_f1"] == pytest.approx(float(np.mean(2 * tp[seen] / (2 * tp + fp + fn)[seen])),
                                                            abs=1e-6)
    rows = result.by_group["span"]
    assert sum(g["windows"] for g in rows.values()) == test_idx.size
    assert sum(g["terrain/accuracy"] * g["windows"] for g in rows.values()) / test_idx.size == pytest.approx(
        result.test["terrain/accuracy"], abs=1e-6)
    for g, row in rows.items():  # recall per class present in the group, of the group's own windows
        sel = groups == g
        assert row["windows"] == sel.sum()
        for c, name in enumerate(names):
            mine = sel & (true == c)
            assert (f"terrain/recall/{name}" in row) == mine.any()
            if mine.any():
                assert row[f"terrain/recall/{name}"] == pytest.approx(float(np.mean(predicted[mine] == c)))
    again = score_head(model, data, RUN)  # the head scored as it is: the same figures
    assert again.test == pytest.approx(result.test) and again.matrices == result.matrices and again.epochs == 0


def test_the_heads_weight_decay_is_the_transfers_where_set():
    cfg = config(train={"weight_decay": 1e-4}, transfer={"head": {"weight_decay": 0.05, "lr": 3e-3}})
    assert cfg.transfer.head.optim(cfg.train) == {"optimizer": "adam", "lr": 3e-3, "weight_decay": 0.05,
                                                  "schedule": "constant"}
    assert config().transfer.head.optim(cfg.train)["weight_decay"] == 1e-4  # null: train.weight_decay
    with pytest.raises(ConfigError, match="weight_decay"):
        config(transfer={"head": {"weight_decay": -1}})


def test_transfer_augments_only_the_heads_training_windows_and_makes_class_changes(gpr, tmp_path, messages):
    base = {"tasks": {"terrain": {"attach": "block4"}}}
    plain = transfer(gpr, "terrain", config(**base), tmp_path / "plain")
    turned = transfer(gpr, "terrain", config(**base, transfer={"head": {"augment": {"rotate_deg": 40}}}),
                      tmp_path / "turned")
    assert turned.metrics["windows"] == plain.metrics["windows"]
    a, b, before = (load_model(p).module.state_dict() for p in (plain.out / "model.ckpt", turned.out / "model.ckpt", gpr))
    assert not all(torch.equal(a[k], b[k]) for k in a if k.startswith("heads.terrain."))  # another head
    for k in before:  # the frozen backbone and the old head are untouched
        torch.testing.assert_close(b[k], before[k], msg=k)
    assert load_config(turned.out / "config.yaml").transfer.head.augment.rotate_deg == 40
    assert not any(m.startswith("Class changes made") for m in messages)
    changes = transfer(gpr, "terrain", config(**base, transfer={"head": {"transitions": 1}}), tmp_path / "changes")
    assert changes.metrics["windows"]["test"] == plain.metrics["windows"]["test"]
    assert changes.metrics["windows"]["train"] > plain.metrics["windows"]["train"]
    assert any(m.startswith("Class changes made from the training cycles: ") for m in messages)


def test_calibrate_trains_the_checkpoints_own_head_further(gpr, tmp_path, messages):
    from exotask.errors import CheckpointError

    first = transfer(gpr, "terrain", config(tasks={"terrain": {"attach": "block4"}}), tmp_path / "pop")
    with pytest.raises(CheckpointError, match="no task 'terrain' to calibrate"):
        transfer(gpr, "terrain", config(transfer={"calibrate": True}), tmp_path / "x")
    assert not (tmp_path / "x").exists()
    # a tiny learning rate: the calibrated head must still be the population head, at the checkpoint's block 4
    assert not any("Calibrating" in m for m in messages)
    cal = transfer(first.out / "model.ckpt", "terrain", config(transfer={"calibrate": True, "head": {"lr": 1e-12, "epochs": 1}},
                   seed=7), tmp_path / "cal")
    assert any("Calibrating the checkpoint's 'terrain' head" in m for m in messages)
    a, b = load_model(first.out / "model.ckpt").module, load_model(cal.out / "model.ckpt").module
    assert b.attach["terrain"] == "block4"
    for (name, x), y in zip(a.heads["terrain"].state_dict().items(), b.heads["terrain"].state_dict().values()):
        torch.testing.assert_close(x, y, atol=1e-6, rtol=0, msg=name)
    assert load_model(cal.out / "model.ckpt").meta["history"][-1]["calibrated"] is True
