"""Per-user terrain calibration (issue 10): the window-scale input of heads, training windows in one class,
heads trained on stored frozen features, the experiment's scoring and its people folds."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from exotask.config import load_config, parse_config
from exotask.errors import ConfigError
from exotask.data.fewshot import cycle_intervals, fewshot_split, one_class_windows
from exotask.data.pipeline import PipelineSettings, build_inputs, build_windows, resample_windows, smooth
from exotask.data.specs import FewShotSplit
from exotask.data.windowset import WindowSet
from exotask.experiments.data_efficiency import calibration_folds, score_windows, scored_windows
from exotask.experiments.frozen import frozen_for, train_head_on_features
from exotask.gait.contact import ContactSettings
from exotask.model.checkpoint import load_model
from exotask.model.scale import WindowScaleHead
from exotask.recordings.synth import SynthSettings, generate
from exotask.workflows.fit import fit
from exotask.workflows.transfer import KeepFrozenInEval, freeze, train_and_test, train_only, transfer
from exotask_plugins.terrain import TerrainTask

quiet = lambda m: None  # noqa: E731
SYNTH3 = dict(subjects=2, cadences=[100], seconds=10.0, seed=5)  # 3 terrains, ~7 cycles per recording


def config(**over):
    raw = {"seed": 2, "data": {"synth": SYNTH3}, "pipeline": {"stride": 4},
           "train": {"epochs": 1, "batch_size": 64, "lr": 1e-3}, "transfer": {"epochs": 2, "train_cycles": 3}}
    for k, v in over.items():
        raw[k] = {**raw.get(k, {}), **v} if isinstance(v, dict) else v
    return parse_config(raw)


@pytest.fixture(scope="module")
def gpr(tmp_path_factory):
    out = tmp_path_factory.mktemp("gpr") / "run"
    fit(config(), ["gait_phase"], out, say=quiet)
    return out / "model.ckpt"


@pytest.fixture(scope="module")
def recordings():
    return generate(SynthSettings(**SYNTH3))


@pytest.fixture(scope="module")
def windows(recordings):
    return WindowSet(recordings, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def test_window_scale_is_each_channels_min_and_max_before_scaling(recordings):
    rec, settings = recordings[0], PipelineSettings()
    ends = np.array([200, 321, rec.n_samples - 1])
    spans = np.full(3, 80)
    x, scale = build_inputs(rec.imu, ends, spans, settings)
    smoothed = smooth(resample_windows(rec.imu.astype(np.float32), ends, spans, settings.length), settings.smoothing)
    np.testing.assert_allclose(scale[:, :6], smoothed.min(axis=1), rtol=1e-6)
    np.testing.assert_allclose(scale[:, 6:], smoothed.max(axis=1), rtol=1e-6)
    np.testing.assert_array_equal(x, build_windows(rec.imu, ends, spans, settings))
    # the scaled window is blind to an offset and a gain of a channel; the scale is not
    shifted = rec.imu.copy()
    shifted[:, 0] = 3.0 * shifted[:, 0] + 5.0
    x2, scale2 = build_inputs(shifted, ends, spans, settings)
    np.testing.assert_allclose(x2, x, atol=1e-5)
    np.testing.assert_allclose(scale2[:, 0], 3.0 * scale[:, 0] + 5.0, rtol=1e-5)


def test_a_window_scale_head_trains_saves_loads_and_exports(gpr, tmp_path, recordings):
    cfg = config(tasks={"terrain": {"window_scale": True}})
    res = transfer(gpr, "terrain", cfg, None, tmp_path / "tc", say=quiet)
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

    export_model(res.out / "model.ckpt", tmp_path / "m.onnx", say=quiet)
    raw = np.stack([rec.imu[e - 79 : e + 1] for e in ends]).astype(np.float32)
    _, terrain = StreamPredictor(tmp_path / "m.onnx").predict_windows(raw)
    np.testing.assert_allclose(terrain, torch.softmax(out["terrain"], -1).numpy(), atol=1e-4)


@pytest.fixture(scope="module")
def mixed(recordings):
    """The recordings relabelled level (first half), ascent, descent (a quarter each): windows after each change
    span two terrains."""
    import dataclasses

    out = []
    for rec in recordings:
        third = np.searchsorted([0.5, 0.75], np.arange(rec.n_samples) / rec.n_samples, side="right")
        out.append(dataclasses.replace(rec, labels={"terrain": np.array(TerrainTask().class_names())[third]}))
    return WindowSet(out, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def test_one_class_training_windows_never_start_on_another_terrain(mixed):
    windows = mixed
    spec = FewShotSplit.of(3, None, 1.0, 0, False, ContactSettings(), "one_class")
    pure, _ = fewshot_split(windows, "terrain", spec)
    every, _ = fewshot_split(windows, "terrain", FewShotSplit.of(3, None, 1.0, 0, False, ContactSettings()))
    assert one_class_windows(windows, "terrain", pure.train).all()
    assert not one_class_windows(windows, "terrain", every.train).all()  # some cycles follow a change
    assert set(pure.train) < set(every.train)
    np.testing.assert_array_equal(pure.test, every.test)  # what tests does not change
    assert spec.record()["train_windows"] == "one_class" and "train_windows" not in FewShotSplit.of(
        3, None, 1.0, 0, False, ContactSettings()).record()  # the 0.1 record is unchanged


def test_calibration_never_tests_a_training_cycle_or_a_window_overlapping_one(windows):
    for seed in range(3):
        split, _ = fewshot_split(windows, "terrain", FewShotSplit.of(2, None, 1.0, seed, False, ContactSettings()))
        cand = cycle_intervals(windows, "terrain", ContactSettings())
        k = np.unique(np.searchsorted(cand.start, windows.ends[split.train], side="right") - 1)
        starts = windows.ends[split.test] - windows.spans.max() + 1
        for s, e in zip(cand.start[k], cand.end[k]):  # no test window shares a sample with a training cycle
            assert not np.any((windows.ends[split.test] >= s) & (starts < e))


def test_changes_made_from_training_cycles_start_in_another_class_and_use_only_what_training_reads(windows):
    from exotask.data.transitions import training_intervals, with_transitions

    split, _ = fewshot_split(windows, "terrain", FewShotSplit.of(3, None, 1.0, 0, False, ContactSettings()))
    intervals = training_intervals(windows, "terrain", split.train)
    assert np.isin(windows.ends[split.train], np.concatenate([np.arange(s, e) for s, e in
                                                              zip(intervals.start, intervals.end)])).all()
    combined, idx = with_transitions(windows, "terrain", split.train, 2, seed=0)
    n = len(windows.recordings)
    assert np.array_equal(combined.ends[: windows.ends.size], windows.ends)  # the person's windows keep their indices
    assert np.array_equal(idx[: split.train.size * windows.n_copies], windows.windows_of(split.train))
    made = np.unique(idx[split.train.size * windows.n_copies:] // combined.n_copies)
    assert (combined.end_recording[made] >= n).all()
    assert len(combined.recordings) - n == 2 * len(intervals)  # two changes into each training interval
    assert not one_class_windows(combined, "terrain", made).any()  # every window made starts in another class
    # the last window span of an A interval, then the start of a B interval: every sample is one training reads
    read = np.zeros(windows.signal.shape[0], dtype=bool)
    span = windows.spans.max()
    for e in windows.ends[split.train]:
        read[e - span + 1 : e + 1] = True
    pool = windows.signal[read]
    for rec in combined.recordings[n:]:
        assert all((np.abs(pool - row).sum(axis=1) == 0).any() for row in rec.imu[:: 7])
        label = rec.labels["terrain"]
        assert (label[:span] == "").all() and (label[span:] != "").all() and len(set(label[span:])) == 1
    again, idx2 = with_transitions(windows, "terrain", split.train, 2, seed=0)
    assert np.array_equal(idx, idx2) and np.array_equal(again.signal, combined.signal)  # seeded


def test_held_back_cycles_are_drawn_from_the_same_k_and_neither_train_nor_test(windows):
    cand = cycle_intervals(windows, "terrain", ContactSettings())

    def cycles_of(ends):  # the candidate cycle each window end lies in
        return set(np.unique(np.searchsorted(cand.start, windows.ends[ends], side="right") - 1).tolist())

    for seed in range(3):
        full, _ = fewshot_split(windows, "terrain", FewShotSplit.of(3, None, 1.0, seed, False, ContactSettings()))
        held, _ = fewshot_split(windows, "terrain", FewShotSplit.of(3, None, 1.0, seed, False, ContactSettings(),
                                                                   held_back=1))
        assert held.val.size and not set(held.val) & set(held.train)
        # the same K cycles per terrain: train + held back = the plain split's training windows, and the same test
        np.testing.assert_array_equal(np.union1d(held.train, held.val), full.train)
        np.testing.assert_array_equal(held.test, full.test)
        train_cls = windows.targets["terrain"][windows.ends[held.train]]
        val_cls = windows.targets["terrain"][windows.ends[held.val]]
        assert set(val_cls.tolist()) == {0, 1, 2} == set(train_cls.tolist())
        assert len(cycles_of(held.val)) == 3 and len(cycles_of(held.train)) == 6  # one cycle per terrain held back
        starts = windows.ends[held.test] - windows.spans.max() + 1
        for c in cycles_of(held.val):  # no test window shares a sample with a held-back cycle
            assert not np.any((windows.ends[held.test] >= cand.start[c]) & (starts < cand.end[c]))
    with pytest.raises(ValueError, match="leaves none to train"):
        FewShotSplit.of(3, None, 1.0, 0, False, ContactSettings(), held_back=3)
    with pytest.raises(ConfigError, match="held_back_cycles 3 must be below the 3"):
        config(transfer={"held_back_cycles": 3})


def test_held_back_epochs_is_the_epoch_of_lowest_held_back_loss():
    from exotask.workflows.transfer import held_back_epochs

    class Fake:
        def __init__(self, losses):
            self.losses = losses

        def __call__(self, curve):
            for loss in self.losses:  # what Lightning hands the callback after each epoch's validation
                curve.on_train_epoch_end(SimpleNamespace(callback_metrics={"val/terrain/loss": torch.tensor(loss)}), None)

    assert held_back_epochs(Fake([0.9, 0.5, 0.4, 0.45, 0.4]), "terrain") == (3, pytest.approx([0.9, 0.5, 0.4, 0.45, 0.4]))
    assert held_back_epochs(Fake([0.3, 0.5]), "terrain")[0] == 1
    with pytest.raises(ValueError, match="no validation loss"):
        held_back_epochs(lambda curve: None, "terrain")


def test_transfer_with_held_back_cycles_trains_all_of_them_for_the_chosen_epochs(gpr, tmp_path):
    msgs = []
    cfg = config(tasks={"terrain": {"attach": "block4"}}, transfer={"epochs": 4, "held_back_cycles": 1})
    run = transfer(gpr, "terrain", cfg, None, tmp_path / "held", say=msgs.append)
    history = load_model(run.out / "model.ckpt").meta["history"][-1]
    losses = history["held_back"]["loss_per_epoch"]
    assert len(losses) == 4 and history["epochs"] == int(np.argmin(losses)) + 1
    assert any(f"lowest loss after epoch {history['epochs']} of 4" in m for m in msgs)
    # every one of the 3 cycles per terrain trains the final head: as many training windows as without holding back
    plain = transfer(gpr, "terrain", config(tasks={"terrain": {"attach": "block4"}}), None, tmp_path / "plain", say=quiet)
    assert run.metrics["windows"] == plain.metrics["windows"]


def _model1(gpr, seed=0):
    loaded = load_model(gpr)
    module = loaded.module.train()
    keep = freeze(module, list(module.backbone.names), True, list(module.tasks))
    torch.manual_seed(seed)
    module.add_task("terrain", TerrainTask(), "block4")
    module.optim = {"optimizer": "adam", "lr": 1e-3}
    return module, [KeepFrozenInEval(keep)]


def test_a_head_trained_on_stored_frozen_features_equals_the_full_training(gpr, windows):
    split, _ = fewshot_split(windows, "terrain", FewShotSplit.of(2, None, 1.0, 0, False, ContactSettings()))
    train_idx = windows.windows_of(split.train)
    full, callbacks = _model1(gpr)
    stored, _ = _model1(gpr)
    assert frozen_for(stored, "terrain")
    train_only(full, windows, train_idx, 3, 32, 0, callbacks)
    train_head_on_features(stored, "terrain", windows, train_idx, 3, 32, 0)
    for (name, a), b in zip(full.heads["terrain"].state_dict().items(), stored.heads["terrain"].state_dict().values()):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4, msg=name)
    unfrozen = copy.deepcopy(stored)
    unfrozen.backbone.blocks[0].requires_grad_(True)
    assert not frozen_for(unfrozen, "terrain")
    with pytest.raises(ValueError, match="not all frozen"):
        train_head_on_features(unfrozen, "terrain", windows, train_idx, 1, 32, 0)


def test_one_scoring_pass_gives_the_test_metrics_and_per_group_recall(gpr, windows):
    split, _ = fewshot_split(windows, "terrain", FewShotSplit.of(2, None, 1.0, 0, False, ContactSettings()))
    module, callbacks = _model1(gpr)
    test_idx = windows.windows_of(split.test)
    logged, matrices = train_and_test(module, windows, windows.windows_of(split.train), test_idx, 1, 64, 0, None,
                                      False, quiet, callbacks)
    groups = np.where(one_class_windows(windows, "terrain", test_idx // windows.n_copies), "one", "change")
    s = score_windows(module, "terrain", windows, test_idx, {"span": groups})
    for key in ("accuracy", "balanced_accuracy", "macro_f1"):
        assert s[key] == pytest.approx(logged[f"terrain/{key}"], abs=1e-6)
    assert s["cross_entropy"] == pytest.approx(logged["terrain/loss"], rel=1e-4)
    assert s["confusion"] == matrices["terrain/confusion"]
    conf = np.array(s["confusion"])
    for c, name in enumerate(TerrainTask().class_names()):
        assert s["recall"][name] == pytest.approx(conf[c, c] / conf[c].sum())
    assert sum(g["windows"] for g in s["by"]["span"].values()) == test_idx.size


def test_deployed_test_lengths_keep_the_middle_window_only(windows):
    ends = np.array([3, 10, 11])
    np.testing.assert_array_equal(scored_windows(windows, ends, "deployed"), ends * 3 + 1)  # 1.6 s of 1.5/1.6/1.7
    np.testing.assert_array_equal(scored_windows(windows, ends, "all"), windows.windows_of(ends))


def test_people_folds_are_consecutive_and_cover_everyone_once():
    people = ["01", "02", "03", "06", "07", "09", "11"]
    assert calibration_folds(people, 4) == [["01", "02"], ["03", "06"], ["07", "09"], ["11"]]
    assert calibration_folds(people, None) == [[p] for p in people]
    assert calibration_folds(people, 10) == [[p] for p in people]
    assert calibration_folds(people, 1) == [people]


def test_the_experiment_pretrains_one_backbone_per_fold_in_a_shared_folder(tmp_path):
    from exotask.experiments.data_efficiency import data_efficiency

    shared = tmp_path / "backbones"
    cfg = parse_config({
        "seed": 0, "data": {"synth": {"subjects": 3, "cadences": [100], "seconds": 12.0, "seed": 5}},
        "pipeline": {"stride": 4}, "train": {"batch_size": 64, "lr": 1e-3}, "transfer": {"epochs": 1},
        "tasks": {"terrain": {"window_scale": True}},
        "experiment": {"protocol": "per_subject", "calibration_subjects": ["S01", "S02", "S03"],
                       "calibration_folds": 2, "pretrain_dir": str(shared), "seeds": [0], "cycles": [2],
                       "pretrain_epochs": 1, "pretrain_stride": 8, "curve_windows": 100, "test_lengths": "deployed",
                       "models": ["pretrained", "mlp", "population", "population_calibrated"],
                       "population_stride": 8, "population_epochs": 1}})
    res = data_efficiency(cfg, tmp_path / "cal", say=quiet)
    assert sorted(p.name for p in shared.iterdir()) == ["subjectS03", "subjectsS01+S02"]
    meta = torch.load(shared / "subjectsS01+S02" / "model.ckpt", weights_only=True)["exotask"]
    assert {"S01", "S02"} <= set(meta["data"]["exclude_subjects"])
    assert res["folds"] == [["S01", "S02"], ["S03"]]
    runs = res["runs"]
    assert {r["subject"] for r in runs} == {"S01", "S02", "S03"}
    assert all(set(r["recall"]) == {"level_walking", "stair_ascent", "stair_descent"} for r in runs)
    assert "fold" in res["pretrained_from"]
    # one population head per fold, trained on the people outside it, reused by the calibrated model
    assert sorted(p.name for p in (tmp_path / "cal" / "population").iterdir()) == ["subjectS03.pt", "subjectsS01+S02.pt"]
    by = {(r["subject"], r["model"]): r for r in runs}
    assert by[("S01", "population")]["train_windows"] == by[("S01", "population_calibrated")]["train_windows"]
    assert by[("S01", "population")]["cross_entropy"] != by[("S01", "population_calibrated")]["cross_entropy"]
    # held-back cycles (same backbones, people and draws): each calibrated run picks its epoch count, then all K train
    exp = cfg.experiment.model_copy(update={"models": ["pretrained", "population", "population_calibrated"]})
    held = cfg.model_copy(update={"experiment": exp, "transfer": cfg.transfer.model_copy(
        update={"held_back_cycles": 1, "epochs": 3})})
    again = {(r["subject"], r["model"]): r for r in data_efficiency(held, tmp_path / "held", say=quiet)["runs"]}
    for key, run in again.items():
        assert run["train_windows"] == by[key]["train_windows"]
        if key[1] == "population":  # trained on the other people only: nothing to choose
            assert "held_back_loss" not in run
        else:
            assert len(run["held_back_loss"]) == 3 and run["epochs"] == int(np.argmin(run["held_back_loss"])) + 1

    # the head's training windows through a turned sensor: the same windows train, the head is another;
    # with changes made from the training cycles: more windows train, the same ones test
    model1 = cfg.experiment.model_copy(update={"models": ["pretrained"]})
    for name, change in (("turned", {"augment": {"rotate_deg": 40}}), ("changes", {"transitions": 1})):
        variant = cfg.model_copy(update={"experiment": model1, "transfer": type(cfg.transfer).model_validate(
            {**cfg.transfer.model_dump(), **change})})
        for run in data_efficiency(variant, tmp_path / name, say=quiet)["runs"]:
            plain = by[(run["subject"], "pretrained")]
            assert run["test_windows"] == plain["test_windows"] and run["cross_entropy"] != plain["cross_entropy"]
            assert (run["train_windows"] > plain["train_windows"]) == (name == "changes")


def test_the_heads_weight_decay_is_the_transfers_where_set():
    from exotask.config import head_optim

    cfg = config(train={"weight_decay": 1e-4}, transfer={"weight_decay": 0.05, "lr": 3e-3})
    assert head_optim(cfg.train, cfg.transfer) == {"optimizer": "adam", "lr": 3e-3, "weight_decay": 0.05,
                                                   "schedule": "constant"}
    assert head_optim(cfg.train, config().transfer)["weight_decay"] == 1e-4  # null: train.weight_decay
    with pytest.raises(ConfigError, match="weight_decay"):
        config(transfer={"weight_decay": -1})


def test_transfer_augments_only_the_heads_training_windows_and_makes_class_changes(gpr, tmp_path):
    base = {"tasks": {"terrain": {"attach": "block4"}}}
    plain = transfer(gpr, "terrain", config(**base), None, tmp_path / "plain", say=quiet)
    turned = transfer(gpr, "terrain", config(**base, transfer={"augment": {"rotate_deg": 40}}), None,
                      tmp_path / "turned", say=quiet)
    assert turned.metrics["windows"] == plain.metrics["windows"]
    a, b, before = (load_model(p).module.state_dict() for p in (plain.out / "model.ckpt", turned.out / "model.ckpt", gpr))
    assert not all(torch.equal(a[k], b[k]) for k in a if k.startswith("heads.terrain."))  # another head
    for k in before:  # the frozen backbone and the old head are untouched
        torch.testing.assert_close(b[k], before[k], msg=k)
    assert load_config(turned.out / "config.yaml").transfer.augment.rotate_deg == 40
    msgs = []
    changes = transfer(gpr, "terrain", config(**base, transfer={"transitions": 1}), None, tmp_path / "changes",
                       say=msgs.append)
    assert changes.metrics["windows"]["test"] == plain.metrics["windows"]["test"]
    assert changes.metrics["windows"]["train"] > plain.metrics["windows"]["train"]
    assert any(m.startswith("Class changes made from the training cycles: ") for m in msgs)


def test_a_person_without_every_class_cannot_be_calibrated(tmp_path):
    import dataclasses

    from exotask.errors import ConfigError
    from exotask.experiments.data_efficiency import _person_windows

    cfg = config()
    recs = [dataclasses.replace(r, labels={"terrain": np.where(r.labels["terrain"] == "stair_descent", "",
                                                               r.labels["terrain"])}) for r in generate(SynthSettings(**SYNTH3))]
    with pytest.raises(ConfigError, match="subject S01 has no samples of stair_descent"):
        _person_windows(cfg, recs, "S01", "terrain", TerrainTask())


def test_calibrate_trains_the_checkpoints_own_head_further(gpr, tmp_path):
    from exotask.errors import CheckpointError

    first = transfer(gpr, "terrain", config(tasks={"terrain": {"attach": "block4"}}), None, tmp_path / "pop", say=quiet)
    with pytest.raises(CheckpointError, match="no task 'terrain' to calibrate"):
        transfer(gpr, "terrain", config(transfer={"calibrate": True}), None, tmp_path / "x", say=quiet)
    assert not (tmp_path / "x").exists()
    msgs = []
    # a tiny learning rate: the calibrated head must still be the population head, at the checkpoint's block 4
    cal = transfer(first.out / "model.ckpt", "terrain", config(transfer={"calibrate": True, "lr": 1e-12, "epochs": 1},
                   seed=7), None, tmp_path / "cal", say=msgs.append)
    assert any("Calibrating the checkpoint's 'terrain' head" in m for m in msgs)
    a, b = load_model(first.out / "model.ckpt").module, load_model(cal.out / "model.ckpt").module
    assert b.attach["terrain"] == "block4"
    for (name, x), y in zip(a.heads["terrain"].state_dict().items(), b.heads["terrain"].state_dict().values()):
        torch.testing.assert_close(x, y, atol=1e-6, rtol=0, msg=name)
    assert load_model(cal.out / "model.ckpt").meta["history"][-1]["calibrated"] is True


def test_models_at_limits_a_model_to_some_k_and_is_validated():
    from exotask.errors import ConfigError

    exp = parse_config({"experiment": {"cycles": [1, 5], "models": ["pretrained", "scratch"],
                                       "models_at": {"scratch": [5]}}}).experiment
    assert [k for k in exp.cycles if exp.runs_at("scratch", k)] == [5]
    assert [k for k in exp.cycles if exp.runs_at("pretrained", k)] == [1, 5]
    with pytest.raises(ConfigError, match="models_at.scratch: \\[2\\] not in experiment.cycles"):
        parse_config({"experiment": {"cycles": [1, 5], "models": ["scratch"], "models_at": {"scratch": [2]}}})
    with pytest.raises(ConfigError, match="models_at names mlp"):
        parse_config({"experiment": {"models": ["scratch"], "models_at": {"mlp": [5]}}})
    with pytest.raises(ConfigError, match="population heads need protocol: per_subject"):
        parse_config({"experiment": {"models": ["pretrained", "population"]}})


def test_command_line_sweep_narrows_the_configs_models_at():
    from exotask.config import narrow_models_at

    config = {"models": ["pretrained", "scratch", "mlp", "population"], "cycles": [1, 5, 20],
              "models_at": {"pretrained": [5], "scratch": [5, 20], "mlp": [5], "population": [5]}}
    # --models scratch,mlp --cycles 20: the entries of models not run go, scratch keeps 20, mlp (no K left) runs at 20
    narrowed = narrow_models_at({**config, "models": ["scratch", "mlp"], "cycles": [20]})
    assert narrowed["models_at"] == {"scratch": [20]}
    exp = parse_config({"experiment": narrowed}).experiment
    assert exp.runs_at("scratch", 20) and exp.runs_at("mlp", 20)
    assert narrow_models_at(config)["models_at"] == {"pretrained": [5], "scratch": [5, 20], "mlp": [5],
                                                     "population": [5]}
    assert narrow_models_at({"models": ["mlp"]}) == {"models": ["mlp"]}  # nothing to narrow


def test_a_backbone_pretrained_jointly_with_the_task_gets_a_new_head_of_it(tmp_path):
    from exotask.experiments.data_efficiency import _build, data_efficiency

    shared = tmp_path / "backbones"
    cfg = parse_config({
        "seed": 0, "data": {"synth": {"subjects": 2, "cadences": [100], "seconds": 12.0, "seed": 5}},
        "pipeline": {"stride": 4}, "train": {"batch_size": 64, "lr": 1e-3}, "transfer": {"epochs": 1},
        "experiment": {"protocol": "per_subject", "pretrain_task": ["gait_phase", "terrain"],
                       "pretrain_dir": str(shared), "seeds": [0], "cycles": [2], "pretrain_epochs": 1,
                       "pretrain_stride": 8, "curve_windows": 100, "test_lengths": "deployed",
                       "models": ["pretrained", "population_calibrated"], "population_stride": 8,
                       "population_epochs": 1}})
    assert cfg.experiment.pretrain_tasks == ["gait_phase", "terrain"]
    res = data_efficiency(cfg, tmp_path / "cal", say=quiet)
    ckpt = shared / "subjectS01" / "model.ckpt"
    loaded = load_model(ckpt)
    assert set(loaded.module.tasks) == {"gait_phase", "terrain"}  # both trained with the backbone
    assert {(r["subject"], r["model"]) for r in res["runs"]} == {
        (s, m) for s in ("S01", "S02") for m in ("pretrained", "population_calibrated")}
    # Model 1 replaces the pretrained terrain head by a freshly initialised one at the attach block
    module, _ = _build("pretrained", cfg, ckpt, "terrain", TerrainTask(), "block4", cfg.backbone)
    old, new = loaded.module.heads["terrain"].state_dict(), module.heads["terrain"].state_dict()
    assert old.keys() == new.keys() and any(not torch.equal(old[k], new[k]) for k in old)
    assert set(module.tasks) == {"gait_phase", "terrain"}
    assert [p.requires_grad for p in module.heads["gait_phase"].parameters()] == [False] * len(
        list(module.heads["gait_phase"].parameters()))
    # joint_head*: the pretrained terrain head itself trains, every block and the other head frozen
    joint, _ = _build("joint_head_calibrated", cfg, ckpt, "terrain", TerrainTask(), "block4", cfg.backbone)
    kept = joint.heads["terrain"].state_dict()
    assert old.keys() == kept.keys() and all(torch.equal(old[k], kept[k]) for k in old)
    assert all(p.requires_grad for p in joint.heads["terrain"].parameters())
    assert not any(p.requires_grad for p in joint.backbone.parameters())
    assert not any(p.requires_grad for p in joint.heads["gait_phase"].parameters())
    with pytest.raises(ConfigError, match="pretrained with a head of 'terrain' at block3"):
        _build("joint_head", cfg, ckpt, "terrain", TerrainTask(), "block3", cfg.backbone)
    with pytest.raises(ConfigError, match="pretrain_task must include it"):
        parse_config({"experiment": {"models": ["joint_head"], "pretrain_task": "gait_phase"}})
    # a string is one task
    assert parse_config({"experiment": {"pretrain_task": "gait_phase"}}).experiment.pretrain_tasks == ["gait_phase"]
